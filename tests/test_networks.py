"""The shared building blocks: the in-place ensemble MLP against plain autograd, and CPU memory retention."""

from __future__ import annotations

import subprocess
import sys

import pytest
import torch

from lerobot_histcql.networks import CriticEnsemble, EnsembleMLP, _EnsembleMLPFunction


def reference_forward(mlp: EnsembleMLP, x: torch.Tensor, detach_params: bool) -> torch.Tensor:
    """The same ensemble MLP composed from autograd's own ops: the reference kept next to it."""
    return mlp.reference_forward(x, detach_params=detach_params)


@pytest.mark.parametrize("input_rank", [2, 3])
@pytest.mark.parametrize("input_needs_grad", [False, True])
@pytest.mark.parametrize("detach_params", [False, True])
def test_ensemble_mlp_matches_autograd(input_rank, input_needs_grad, detach_params):
    torch.manual_seed(0)
    mlp = EnsembleMLP(3, 5, (7, 6), 2).double()
    shape = (3, 9, 5) if input_rank == 3 else (9, 5)
    x = torch.randn(*shape, dtype=torch.double, requires_grad=input_needs_grad)
    out, ref = mlp(x, detach_params=detach_params), reference_forward(mlp, x, detach_params)
    torch.testing.assert_close(out, ref)
    wrt = ([x] if input_needs_grad else []) + ([] if detach_params else list(mlp.parameters()))
    if not wrt:
        assert not out.requires_grad
        return
    g = torch.randn_like(out)
    for got, want in zip(torch.autograd.grad(out, wrt, g), torch.autograd.grad(ref, wrt, g), strict=True):
        torch.testing.assert_close(got, want)
    if detach_params:  # the weights are cut from the graph: nothing may reach them
        mlp(x, detach_params=True).backward(g)
        assert all(p.grad is None for p in mlp.parameters())


def test_ensemble_mlp_gradcheck():
    torch.manual_seed(1)
    mlp = EnsembleMLP(2, 4, (6, 5), 1).double()
    x = torch.randn(2, 7, 4, dtype=torch.double, requires_grad=True)
    params = [layer.weight for layer in mlp.layers] + [layer.bias for layer in mlp.layers]
    assert torch.autograd.gradcheck(lambda x, *p: _EnsembleMLPFunction.apply(x, None, *p), (x, *params))
    # Three states with four actions each: the first layer split into its state and action parts.
    states = torch.randn(2, 3, 2, dtype=torch.double, requires_grad=True)
    pairs = torch.randn(3 * 4, 2, dtype=torch.double, requires_grad=True)
    assert torch.autograd.gradcheck(_EnsembleMLPFunction.apply, (states, pairs, *params))


@pytest.mark.parametrize("per_member_states", [False, True])
@pytest.mark.parametrize("detach_params", [False, True])
def test_critic_ensemble_matches_critics_on_concatenated_pairs(per_member_states, detach_params):
    """Q_i(z_b, a_bk) as the critics of robomimic compute it: an MLP on the concatenation [z_b, a_bk]."""
    torch.manual_seed(3)
    critics = CriticEnsemble(2, 5, 3, (8, 6)).double()
    z = torch.randn(*((2,) if per_member_states else ()), 4, 5, dtype=torch.double, requires_grad=True)
    actions = torch.randn(4, 7, 3, dtype=torch.double, requires_grad=True)
    q = critics(z, actions, detach_params=detach_params)
    pairs = torch.cat(
        [z.expand(2, -1, -1).unsqueeze(2).expand(-1, -1, 7, -1), actions.expand(2, -1, -1, -1)], -1
    )
    ref = reference_forward(critics.net, pairs.reshape(2, 4 * 7, 8), detach_params).reshape(2, 4, 7)
    torch.testing.assert_close(q, ref)
    wrt = [z, actions] + ([] if detach_params else list(critics.parameters()))
    g = torch.randn_like(q)
    for got, want in zip(torch.autograd.grad(q, wrt, g), torch.autograd.grad(ref, wrt, g), strict=True):
        torch.testing.assert_close(got, want)
    assert critics(z, actions[:, 0]).shape == (2, 4)  # one action per state


RETENTION_PROBE = """
import ctypes, sys, torch
from lerobot_histcql.cpu_memory import retain_freed_cpu_memory


class MallInfo2(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
                 "fordblks", "keepcost")]


libc = ctypes.CDLL("libc.so.6")
if not hasattr(libc, "mallinfo2"):  # glibc < 2.33
    print("no-mallinfo2")
    sys.exit(0)
libc.mallinfo2.restype = MallInfo2
if sys.argv[1] == "retain":
    assert retain_freed_cpu_memory()
x = torch.ones(2, 7936, 512)  # the critics' largest activation at batch 256: 32 MB
del x
info = libc.mallinfo2()
print(info.arena, info.fordblks)  # heap size and its free part, after the tensor was freed
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc malloc only")
def test_retained_cpu_memory_keeps_a_freed_activation_for_reuse():
    def heap_after_free(mode: str) -> tuple[int, int]:
        out = subprocess.run(
            [sys.executable, "-c", RETENTION_PROBE, mode], capture_output=True, text=True, check=True
        )
        if "no-mallinfo2" in out.stdout:
            pytest.skip("glibc without mallinfo2")
        arena, free = out.stdout.split()
        return int(arena), int(free)

    size = 2 * 7936 * 512 * 4
    _, default_free = heap_after_free("default")
    arena, free = heap_after_free("retain")
    # By default glibc maps such a block on its own and unmaps it on free: it is gone from the process.
    assert default_free < size
    # Retained, it stays in the heap as free space, ready for the next activation of that size.
    assert free >= size and arena >= size


@pytest.mark.parametrize("detach_params", [False, True])
def test_ensemble_mlp_on_state_action_pairs_matches_its_reference(detach_params):
    """The split first layer (each state's part once for its K actions) against the built pairs."""
    torch.manual_seed(4)
    mlp = EnsembleMLP(2, 5 + 3, (8, 6), 1).double()
    states = torch.randn(2, 4, 5, dtype=torch.double, requires_grad=True)
    pairs = torch.randn(4 * 7, 3, dtype=torch.double, requires_grad=True)
    out = mlp(states, pairs, detach_params=detach_params)
    ref = mlp.reference_forward(states, pairs, detach_params=detach_params)
    assert out.shape == ref.shape == (2, 4 * 7, 1)
    torch.testing.assert_close(out, ref)
    wrt = [states, pairs] + ([] if detach_params else list(mlp.parameters()))
    g = torch.randn_like(out)
    for got, want in zip(torch.autograd.grad(out, wrt, g), torch.autograd.grad(ref, wrt, g), strict=True):
        torch.testing.assert_close(got, want)


def test_ensemble_mlp_under_autocast_matches_autograd():
    """`--policy.use_amp=true`: the backward casts as the forward did, as autograd's own ops do."""
    torch.manual_seed(2)
    mlp = EnsembleMLP(2, 6, (16, 8), 1)
    x = torch.randn(2, 12, 6)
    grads = []
    for forward in (mlp, lambda x: reference_forward(mlp, x, False)):
        mlp.zero_grad()
        with torch.autocast("cpu", dtype=torch.bfloat16):
            out = forward(x)
        assert out.dtype == torch.bfloat16
        out.float().pow(2).mean().backward()
        grads.append([p.grad.clone() for p in mlp.parameters()])
    for got, want in zip(*grads, strict=True):
        assert got.dtype == torch.float32
        torch.testing.assert_close(got, want)


@pytest.mark.parametrize("with_pairs", [False, True])
def test_ensemble_mlp_under_torch_func_transforms_matches_its_reference(with_pairs):
    """Inside vmap / grad (batched seeds) `forward` takes `plain_forward`: per vmapped member, the values
    and parameter gradients of `reference_forward`, with and without state-action pairs."""
    from torch.func import functional_call, grad, stack_module_state, vmap

    torch.manual_seed(5)
    mlps = [EnsembleMLP(2, 5 + 3, (8, 6), 1).double() for _ in range(3)]
    params, _ = stack_module_state(mlps)
    states = torch.randn(3, 2, 4, 5, dtype=torch.double)
    pairs = torch.randn(3, 4 * 7, 3, dtype=torch.double) if with_pairs else None
    if not with_pairs:
        states = torch.randn(3, 2, 9, 8, dtype=torch.double)

    def loss(p, x, a):
        return functional_call(mlps[0], p, (x, a)).pow(2).sum()

    got = vmap(grad(loss), in_dims=(0, 0, 0 if with_pairs else None))(params, states, pairs)
    for s, mlp in enumerate(mlps):
        out = mlp.reference_forward(states[s], None if pairs is None else pairs[s])
        want = torch.autograd.grad(out.pow(2).sum(), list(mlp.parameters()))
        for (name, _), w in zip(mlp.named_parameters(), want, strict=True):
            torch.testing.assert_close(got[name][s], w)
