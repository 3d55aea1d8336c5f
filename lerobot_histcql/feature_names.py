"""Per-dimension observation names, shared by the env configs and the policies.

A policy remembers the names of every dimension it was trained on (from the dataset's `names`); an env
config attaches its own names to every observation (`AttachFeatureNamesStep` in its env-side pipeline).
The policy then refuses an observation composed differently from its training data, naming the first
differing dimension, even where the sizes happen to agree.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from lerobot.processor import ObservationProcessorStep, ProcessorStepRegistry

# Observation entry that carries an env's per-dimension names to the policy.
FEATURE_NAMES_KEY = "observation.histcql_feature_names"


class FeatureMismatchError(ValueError):
    """The observations offered to a policy are composed differently from the ones it was trained on."""


def names_list(names: Any, size: int) -> list[str]:
    """Per-dimension names from a dataset feature's `names` (a list, or a dict holding one list)."""
    if isinstance(names, dict) and len(names) == 1:
        names = next(iter(names.values()))
    if isinstance(names, (list, tuple)) and len(names) == size and all(isinstance(n, str) for n in names):
        return list(names)
    return [str(i) for i in range(size)]


def check_feature_names(expected: dict[str, list[str]], actual: dict[str, list[str]]) -> None:
    """Raise `FeatureMismatchError` naming the first dimension where `actual` differs from `expected`.

    Both map a feature key (e.g. `observation.environment_state`) to its per-dimension names.
    """
    for key, want in expected.items():
        if key not in actual:
            raise FeatureMismatchError(f"the policy reads '{key}' but the environment does not provide it")
        got = actual[key]
        for i in range(max(len(want), len(got))):
            w = want[i] if i < len(want) else "<nothing>"
            g = got[i] if i < len(got) else "<nothing>"
            if w != g:
                raise FeatureMismatchError(
                    f"'{key}' dimension {i} differs: the policy was trained on '{w}' but the environment "
                    f"provides '{g}' (trained on {len(want)} dimensions, offered {len(got)})"
                )


def check_checkpoint_shapes(trained: dict[str, list[int]], offered: dict[str, list[int]]) -> None:
    """Raise `FeatureMismatchError` for the first feature a checkpoint was trained on (key -> shape, from
    its `config.json`) that `offered` (the features it is loaded with) lacks or gives another shape.

    `lerobot-eval` replaces a checkpoint's action feature by the env's before loading the weights; without
    this the first sign of another env is a state-dict size mismatch deep in a traceback.
    """
    for key, want in trained.items():
        if key not in offered:
            raise FeatureMismatchError(
                f"the checkpoint was trained on '{key}' but it is loaded without it (offered: {sorted(offered)})"
            )
        got = list(offered[key])
        if list(want) != got:
            raise FeatureMismatchError(
                f"'{key}' is offered with shape {tuple(got)} (under lerobot-eval: the env's) but the "
                f"checkpoint was trained on shape {tuple(want)}"
            )


@dataclass
@ProcessorStepRegistry.register(name="histcql_attach_feature_names")
class AttachFeatureNamesStep(ObservationProcessorStep):
    """Env-side step: attach the env's per-dimension observation names to every observation.

    An env config returns it from `get_env_processors()` with its `feature_names`.
    """

    feature_names: dict[str, list[str]] = field(default_factory=dict)

    def observation(self, observation: dict[str, Any]) -> dict[str, Any]:
        observation[FEATURE_NAMES_KEY] = self.feature_names
        return observation

    def get_config(self) -> dict[str, Any]:
        return {"feature_names": {k: list(v) for k, v in self.feature_names.items()}}

    def transform_features(self, features):
        return features
