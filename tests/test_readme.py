"""The README is the contract with users and with CI.

- Its Quick start has the two commands, and CI runs both in one venv, the test command exactly.
- The Walkthrough's commands print what its comments say they print (a comment line ``# TEXT`` right
  after a command is a line of its output; ``...`` stands for anything).
- Every ```python block of README.md and docs/*.md runs as written, from a directory that is not the
  repository (so no example leans on relative paths), the blocks of one page in order in one namespace
  (a page may build on its earlier blocks). Examples that need a vehicle start the bundled mock
  themselves and stop it.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_BLOCK = re.compile(r"^```python\n(.*?)^```", flags=re.S | re.M)


def _quick_start_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return [b.strip() for b in re.findall(r"```bash\n(.*?)```", section, flags=re.S)]


def test_quick_start_has_exactly_two_commands() -> None:
    commands = _quick_start_commands()
    assert len(commands) == 2
    assert "uavnav demo" in commands[0]
    assert "pytest" in commands[1]


def test_ci_runs_the_readme_test_command_exactly() -> None:
    ci_lines = (ROOT / ".ci" / "run").read_text().splitlines()
    assert _quick_start_commands()[1] in ci_lines


def test_ci_runs_the_quick_starts_first_command_before_the_test_command() -> None:
    """Both commands in one venv, in that order: what a user does, and what once broke (issue 29)."""
    ci_lines = (ROOT / ".ci" / "run").read_text().splitlines()
    demo = _quick_start_commands()[0].split("&&")[1].split(" --out-dir")[0].strip()   # "uavnav demo"
    first = next(i for i, line in enumerate(ci_lines)
                 if re.match(r"pip install (-q )?\. && ", line) and demo in line)
    assert first < ci_lines.index(_quick_start_commands()[1])


def walkthrough_examples() -> list[tuple[str, list[str]]]:
    """(command, the output lines its comments show) for each Walkthrough command followed by some."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Walkthrough", 1)[1].split("\n## ", 1)[0]
    examples: list[tuple[str, list[str]]] = []
    for block in re.findall(r"```bash\n(.*?)```", section, flags=re.S):
        for line in block.splitlines():
            if line.startswith("# ") and examples and examples[-1][0]:
                examples[-1][1].append(line[2:])
            else:
                examples.append((line.split("  #")[0].strip(), []))
    return [(cmd, out) for cmd, out in examples if out]


def test_the_walkthrough_shows_what_the_program_prints(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    import shlex

    from sitl_mock.process import MockProcess
    from uavnav.cli import main

    examples = walkthrough_examples()
    assert [cmd.split()[1] for cmd, _ in examples] == ["plan", "upload", "fly"]
    monkeypatch.chdir(tmp_path)
    mock = MockProcess(speedup=100, gps_delay_s=0.2, endpoint="tcpin:127.0.0.1:0").start()
    try:
        for cmd, shown in examples:
            argv = shlex.split(cmd.replace("tcp:127.0.0.1:5760", mock.gcs_url))[1:]
            assert main(argv) == 0, cmd
            out = capsys.readouterr()
            printed = [line.rstrip() for line in (out.out + out.err).splitlines()]
            for want in shown:
                pattern = ".*".join(map(re.escape, want.replace("tcp:127.0.0.1:5760", mock.gcs_url)
                                        .split("...")))
                assert any(re.fullmatch(pattern, line) for line in printed), (cmd, want, printed)
    finally:
        mock.stop()


def python_blocks(page: Path) -> list[tuple[int, str]]:
    """(line number, code) of every ```python block of ``page``."""
    text = page.read_text(encoding="utf-8")
    return [(text.count("\n", 0, m.start()) + 2, m.group(1)) for m in _BLOCK.finditer(text)]


def test_the_readme_has_runnable_examples() -> None:
    assert len(python_blocks(ROOT / "README.md")) >= 4


@pytest.mark.timeout(120)
@pytest.mark.parametrize("page", [p for p in PAGES if python_blocks(p)], ids=lambda p: p.name)
def test_python_blocks_run_as_written(page: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {"__name__": f"{page.stem}_examples"}
    for line, code in python_blocks(page):
        where = f"{page.relative_to(ROOT)}:{line}"
        try:
            exec(compile(code, where, "exec"), namespace)
        except Exception as exc:  # name the block, not this test's line
            pytest.fail(f"the python block at {where} does not run: {type(exc).__name__}: {exc}")
    capsys.readouterr()


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_relative_links_point_at_files_that_exist(page: Path) -> None:
    targets = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8"))
    missing = [t for t in targets if "://" not in t and not (page.parent / t).exists()]
    assert not missing, f"{page.relative_to(ROOT)} links to missing files: {missing}"
