"""The docs cannot drift from the code they describe.

- Every flag (`--xxx`) that README.md or a page of docs/ shows for one of the project's commands
  exists in that command's `--help` (each distinct help is run once, as a real subprocess of the
  venv's console script). For the draccus commands (`lerobot-histcql-train`, `lerobot-train`,
  `lerobot-eval`) `--help` lists config fields; the fields of a policy or env type are listed only
  with `--policy.type=<type>` / `--env.type=<type>`, so each help runs with a type, and a command
  line's `--policy.*` / `--env.*` flags are checked against the type it names.
- Every command in the pages' shell blocks exists: a console script in the venv's bin, a make
  target, or a file.
- The README's Prerequisites list exactly the packages `.ci/run` installs, and its test command is
  the one CI runs.
- The README's headline table equals the generated report table it cites, cell for cell.
- Every relative link (and `#anchor`) of the docs resolves.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
LINKED_PAGES = [*PAGES, ROOT / "benchmarks/results/README.md", ROOT / "benchmarks/results/study/FINDINGS.md"]

ARGPARSE_COMMANDS = {
    "lerobot-histcql-convert": {"robomimic", "teleop"},
    "lerobot-histcql-study": {"run", "report", "export", "list"},
    "lerobot-histcql-demos": set(),
    "lerobot-histcql-teleop": set(),
    "lerobot-histcql-robomimic-demos": set(),
}
DRACCUS_COMMANDS = {"lerobot-histcql-train", "lerobot-train", "lerobot-eval"}
# One typed help per draccus command: together they list the fields of both env types and of the
# policy types the docs use most; other policy types get a `lerobot-train --policy.type=T --help`.
DRACCUS_HELP_TYPES = {
    "lerobot-histcql-train": ("cql_ext", "grasp"),
    "lerobot-train": ("bc_rnn", "robomimic"),
    "lerobot-eval": ("cql_rnn", "grasp"),
}
# `--policy.path` is read by LeRobot's parser before draccus (lerobot.configs.parser.PATH_KEY), so
# no help lists it.
PARSER_PATH_FLAGS = {"--policy.path"}
# `sudo` runs the command after it; `apt-get` is the system's package manager (the block is checked
# against .ci/run below). Everything else must be the project's or the venv's.
TRANSPARENT = {"sudo"}
SYSTEM_TOOLS = {"apt-get"}

FLAG = re.compile(r"(?<![\w-])--[A-Za-z][\w.-]*")
FENCE = re.compile(r"^ *```(\w*)\n(.*?)^ *```", re.M | re.S)
SHELL_LANGUAGES = {"bash", "sh", "shell", "console"}
ENV_ASSIGNMENT = re.compile(r"^[A-Z_][A-Z0-9_]*=")


def flags_in(text: str) -> set[str]:
    return {match.group(0).rstrip(".") for match in FLAG.finditer(text)}


# ---- reading the pages -------------------------------------------------------------------------


def shell_lines(block: str) -> list[str]:
    """Command lines of a shell block: `\\` continuations and synopsis lines (`[--x]`) joined."""
    lines: list[str] = []
    continued = False
    for raw in block.splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continued = False
            continue
        if lines and (continued or line.startswith(("[", "--"))):
            lines[-1] += " " + line.rstrip("\\")
        else:
            lines.append(line.rstrip("\\"))
        continued = raw.rstrip().endswith("\\")
    return lines


def segments(line: str) -> list[list[str]]:
    """The simple commands of a line, as token lists (comments dropped, split at && ; |)."""
    try:
        tokens = shlex.split(line, comments=True)
    except ValueError:  # an unbalanced quote in a placeholder: split on blanks instead
        tokens = line.split("#")[0].split()
    result: list[list[str]] = [[]]
    for token in tokens:
        if token in {"&&", "||", ";", "|"}:
            result.append([])
        else:
            result[-1].append(token)
    return [segment for segment in result if segment]


class Invocation:
    """One command on a page: what runs (`command`, `subcommand`) and the flags it shows."""

    def __init__(self, page: Path, tokens: list[str], source: str):
        self.page, self.source = page, source
        while tokens and ENV_ASSIGNMENT.match(tokens[0]):
            tokens = tokens[1:]
        while tokens and tokens[0] in TRANSPARENT:
            tokens = tokens[1:]
        command = tokens[0].removeprefix(".venv/bin/") if tokens else ""
        rest = tokens[1:]
        self.script: Path | None = None
        if command in {"python", "python3"} and rest and rest[0] not in {"-m", "-c"}:
            self.script, rest = Path(rest[0]), rest[1:]
        elif command in {"python", "python3"}:
            rest = []  # `python -m module ...` / `python -c ...`: not a command of ours
        self.command = command
        self.subcommand = rest[0] if rest and rest[0] in ARGPARSE_COMMANDS.get(command, ()) else None
        self.targets = (
            [t for t in rest if not t.startswith("-") and "=" not in t] if command == "make" else []
        )
        self.flags = flags_in(" ".join(rest))
        self.policy_type = self._value(rest, "--policy.type")
        self.env_type = self._value(rest, "--env.type")

    @staticmethod
    def _value(tokens: list[str], flag: str) -> str | None:
        for token in tokens:
            if token.startswith(flag + "="):
                return token.split("=", 1)[1]
        return None

    @property
    def help_key(self) -> tuple[str, ...] | None:
        """Which `--help` lists this command's flags (None: not a command of the project)."""
        if self.script is not None:
            return ("script", str(self.script)) if self.script.parts[:1] == ("examples",) else None
        if self.command in ARGPARSE_COMMANDS:
            return (self.command, self.subcommand) if self.subcommand else (self.command,)
        if self.command in DRACCUS_COMMANDS:
            return (self.command, *DRACCUS_HELP_TYPES[self.command])
        return None

    def __repr__(self) -> str:
        return f"{self.page.relative_to(ROOT)}: {self.source!r}"


def page_invocations(page: Path) -> tuple[list[Invocation], list[Invocation], set[str]]:
    """(commands in shell blocks, commands in inline code, loose flags in inline code)."""
    text = page.read_text()
    blocks: list[Invocation] = []
    for language, body in FENCE.findall(text):
        if language in SHELL_LANGUAGES:
            for line in shell_lines(body):
                blocks += [Invocation(page, seg, line) for seg in segments(line)]
    inline: list[Invocation] = []
    loose: set[str] = set()
    for span in re.findall(r"`([^`\n]+(?:\n[^`\n]+)*)`", FENCE.sub("", text)):
        span = span.replace("\\|", "|")
        words = span.split()
        first = words[0].removeprefix(".venv/bin/") if words else ""
        if first.endswith(".py") and (ROOT / "examples" / first).is_file():
            span, first = f"python examples/{first} " + " ".join(words[1:]), "python"
        if first in ARGPARSE_COMMANDS or first in DRACCUS_COMMANDS or first == "python":
            inline += [Invocation(page, seg, span) for seg in segments(span)]
        elif first.startswith("--"):
            loose |= flags_in(span)
    return blocks, inline, loose


# ---- the commands' help ------------------------------------------------------------------------


def help_argv(key: tuple[str, ...]) -> list[str]:
    if key[0] == "script":
        return [sys.executable, str(ROOT / key[1]), "--help"]
    if key[0] in DRACCUS_COMMANDS:
        command, policy_type, env_type = key
        argv = [str(BIN / command), f"--policy.type={policy_type}"]
        return argv + ([f"--env.type={env_type}"] if env_type else []) + ["--help"]
    return [str(BIN / key[0]), *key[1:], "--help"]


def run_help(key: tuple[str, ...]) -> str:
    env = os.environ | {"HF_HUB_OFFLINE": "1"}
    done = subprocess.run(help_argv(key), capture_output=True, text=True, timeout=300, env=env, cwd=ROOT)
    assert done.returncode == 0, f"{' '.join(help_argv(key))} failed:\n{done.stderr[-2000:]}"
    return done.stdout + done.stderr


class Helps:
    """Flags of every help the docs need, each help run once; draccus fields split by section."""

    def __init__(self, invocations: list[Invocation]):
        keys = {inv.help_key for inv in invocations if inv.help_key}
        keys |= {(command, *types) for command, types in DRACCUS_HELP_TYPES.items()}
        listed = {types[0] for types in DRACCUS_HELP_TYPES.values()}
        wanted_types = {inv.policy_type for inv in invocations if inv.command in DRACCUS_COMMANDS}
        keys |= {("lerobot-train", t, None) for t in wanted_types - listed - {None}}
        with ThreadPoolExecutor(max_workers=4) as pool:
            texts = dict(zip(keys, pool.map(run_help, keys), strict=True))
        self.flags = {key: flags_in(text) for key, text in texts.items()}
        self.policy_fields: dict[str, set[str]] = {}
        self.env_fields: dict[str, set[str]] = {}
        for key, flags in self.flags.items():
            if key[0] in DRACCUS_COMMANDS:
                self.policy_fields.setdefault(key[1], set()).update(
                    f for f in flags if f.startswith("--policy.")
                )
                if key[2]:
                    self.env_fields.setdefault(key[2], set()).update(
                        f for f in flags if f.startswith("--env.")
                    )
        self.everything = set().union(*self.flags.values()) | PARSER_PATH_FLAGS

    def unknown(self, inv: Invocation) -> set[str]:
        """The flags of `inv` that its command's help does not list."""
        own = self.flags[inv.help_key]
        if inv.command not in DRACCUS_COMMANDS:
            return inv.flags - own
        top_level = {f for f in own if not f.startswith(("--policy.", "--env."))} | {
            "--policy.type",
            "--env.type",
        }
        policies = [inv.policy_type] if inv.policy_type else list(self.policy_fields)
        envs = [inv.env_type] if inv.env_type else list(self.env_fields)
        allowed = top_level | PARSER_PATH_FLAGS
        allowed |= set().union(*(self.policy_fields.get(t, set()) for t in policies))
        allowed |= set().union(*(self.env_fields.get(t, set()) for t in envs))
        return inv.flags - allowed


@pytest.fixture(scope="module")
def documented():
    blocks, inline, loose = [], [], set()
    for page in PAGES:
        b, i, flags = page_invocations(page)
        blocks, inline, loose = blocks + b, inline + i, loose | flags
    return blocks, inline, loose


@pytest.fixture(scope="module")
def helps(documented):
    blocks, inline, _ = documented
    return Helps(blocks + inline)


def test_the_pages_show_commands_and_flags(documented):
    # The parser must find what the pages show, or the checks below would pass on nothing.
    blocks, inline, loose = documented
    commands = {inv.command for inv in blocks + inline}
    assert {"lerobot-histcql-convert", "lerobot-histcql-train", "lerobot-eval", "make"} <= commands
    assert sum(len(inv.flags) for inv in blocks + inline) > 100 and len(loose) > 20


def test_every_flag_of_a_command_line_is_in_its_help(documented, helps):
    blocks, inline, _ = documented
    wrong = {repr(inv): sorted(helps.unknown(inv)) for inv in blocks + inline if inv.help_key}
    assert not {k: v for k, v in wrong.items() if v}, "flags the command's --help does not list"


def test_every_loose_flag_is_in_some_help(documented, helps):
    _, _, loose = documented
    assert sorted(loose - helps.everything) == [], "flags in inline code that no command's --help lists"


def make_targets() -> set[str]:
    return set(re.findall(r"^([\w.-]+):", (ROOT / "Makefile").read_text(), re.M))


def test_every_command_in_a_shell_block_exists(documented):
    blocks, _, _ = documented
    missing = []
    for inv in blocks:
        if inv.command == "make":
            missing += [f"{inv}: make {t}" for t in inv.targets if t not in make_targets()]
        elif inv.script is not None:
            missing += [] if (ROOT / inv.script).is_file() else [f"{inv}: no file {inv.script}"]
        elif inv.command not in SYSTEM_TOOLS and not (BIN / inv.command).is_file():
            missing.append(f"{inv}: no {inv.command} in {BIN}")
    assert not missing


def test_readme_prerequisites_and_test_command_are_what_ci_runs():
    ci = (ROOT / ".ci/run").read_text()
    ci_packages = re.search(r'^PREREQUISITES="([^"]+)"', ci, re.M).group(1).split()
    blocks = [body for language, body in FENCE.findall(README.read_text()) if language == "bash"]
    install = [line for body in blocks for line in body.splitlines() if "apt-get install" in line]
    assert len(install) == 1, install
    words = install[0].split("apt-get install", 1)[1].split()
    assert [w for w in words if not w.startswith("-")] == ci_packages
    assert re.search(r"^make test\b", ci, re.M)
    assert any(re.search(r"^make test\b", body, re.M) for body in blocks)


# ---- the headline table ------------------------------------------------------------------------

VALUE = re.compile(r"-?\d+\.\d+ ± \d+\.\d+")


def markdown_tables(text: str) -> list[list[list[str]]]:
    tables, current = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            cells = [cell.strip() for cell in line.strip().strip("|").split("|")]
            if not all(set(cell) <= set("-: ") for cell in cells):
                current.append(cells)
        elif current:
            tables, current = tables + [current], []
    return tables


def readme_headline() -> tuple[Path, list[list[str]]]:
    """The table of the README's results section and the report file it cites."""
    text = README.read_text()
    section = text.split("## Results at a glance", 1)[1].split("\n## ", 1)[0]
    sources = re.findall(r"\]\((benchmarks/results/study/report/[\w.]+\.md)\)", section.split("\n|", 1)[0])
    assert len(sources) == 1, f"the headline must cite one report table, found {sources}"
    tables = markdown_tables(section)
    assert len(tables) == 1, "the README's results section holds one table"
    return ROOT / sources[0], tables[0]


def headline_cells(table: list[list[str]]) -> dict[tuple[str, str], tuple[str, ...]]:
    header, *rows = table
    return {
        (row[0], column): tuple(VALUE.findall(cell))
        for row in rows
        for column, cell in zip(header[1:], row[1:], strict=True)
    }


def test_readme_headline_equals_the_generated_report():
    source, readme_table = readme_headline()
    report_table = markdown_tables(source.read_text())[0]
    readme, report = headline_cells(readme_table), headline_cells(report_table)
    assert readme_table[0][1:] == report_table[0][1:], "columns"
    assert [row[0] for row in readme_table[1:]] == [row[0] for row in report_table[1:]], "rows"
    # Each cell: ours and the thesis', both as the report prints them.
    assert all(len(values) == 2 for values in report.values()), report
    assert readme == report


# ---- links -------------------------------------------------------------------------------------


def github_anchor(heading: str) -> str:
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower().replace("`", ""))
    return text.replace(" ", "-")


def test_every_relative_link_resolves():
    broken = []
    for page in LINKED_PAGES:
        text = FENCE.sub("", page.read_text())
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if re.match(r"\w+://|mailto:", target):
                continue
            path_part, _, anchor = target.partition("#")
            path = (page.parent / path_part).resolve() if path_part else page
            if not path.exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}")
                continue
            if anchor and path.suffix == ".md":
                headings = re.findall(r"^#+ (.+)$", FENCE.sub("", path.read_text()), re.M)
                if anchor not in {github_anchor(h) for h in headings}:
                    broken.append(f"{page.relative_to(ROOT)}: {target} (no such heading)")
    assert not broken
