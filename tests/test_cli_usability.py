"""A newcomer's first commands (issue 31, CLI): ``--version``, bare ``twin`` is help,
"did you mean" for misspelt sub-commands and options, YAML errors with line, column and the
line itself, output files with the umask's mode (0644), not mkstemp's 0600."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
from conftest import PAPER_WORLD

from twin.cli.main import main
from twin.tools.scanfile import write_json_atomic
from twin.tools.version import package_version, source_digest


def _exit(argv: list[str]) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return int(exc.code or 0)


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert _exit(["--version"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("twin ") and package_version() in out and source_digest() in out


def test_bare_twin_prints_the_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert _exit([]) == 0
    cap = capsys.readouterr()
    assert "usage: twin" in cap.out and "compare" in cap.out and "error" not in cap.err


@pytest.mark.parametrize(("argv", "hint"), [
    (["compre"], "did you mean compare?"),
    (["run", "--world", "w.yaml", "--sampels", "720"], "did you mean --samples?"),
    (["map", "--wrld", "w.yaml"], "did you mean --world?"),
])
def test_did_you_mean(argv: list[str], hint: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert _exit(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and hint in err, err


def test_no_suggestion_for_nonsense(capsys: pytest.CaptureFixture[str]) -> None:
    assert _exit(["qqqqqq"]) == 2
    assert "did you mean" not in capsys.readouterr().err


def test_a_yaml_syntax_error_names_line_and_column_and_shows_the_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    w = tmp_path / "w.yaml"
    w.write_text("name: x\nreflectors: [1, 2\nwalls: {}\n")
    assert main(["map", "--world", str(w), "--out", str(tmp_path / "m.yaml")]) == 2
    first, *rest = capsys.readouterr().err.splitlines()
    assert f"{w}: line 3, column 6: valid YAML (expected ',' or ']'" in first, first
    assert rest == ["  3 | walls: {}", "    |      ^"], rest
    assert not (tmp_path / "m.yaml").exists()


def test_output_files_have_the_umask_mode(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        write_json_atomic(tmp_path / "summary.json", {"a": 1})
        assert stat.S_IMODE((tmp_path / "summary.json").stat().st_mode) == 0o644
        os.umask(0o027)
        write_json_atomic(tmp_path / "b.json", {"a": 1})
        assert stat.S_IMODE((tmp_path / "b.json").stat().st_mode) == 0o640
    finally:
        os.umask(old)


def test_a_map_file_has_the_umask_mode(tmp_path: Path) -> None:
    old = os.umask(0o022)
    try:
        out = tmp_path / "m.yaml"
        assert main(["map", "--world", str(PAPER_WORLD), "--seed", "1", "--out", str(out)]) == 0
        assert stat.S_IMODE(out.stat().st_mode) == 0o644
    finally:
        os.umask(old)
