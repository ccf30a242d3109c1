"""Every case of the bad-input corpus fails cleanly (see tests/bad_inputs/corpus.py)."""
from __future__ import annotations

import warnings
from pathlib import Path

import pytest

from bad_inputs.corpus import CASES
from conftest import Result
from usdrig.cli import main

COMPILING = "usdrig: compiling the evaluator"  # the once-per-machine notice, not a warning


@pytest.fixture
def cli(capfd):
    """The CLI in-process, seen as a terminal sees it: what C++ (USD's TF warnings) writes to
    the file descriptors, and Python warnings (numpy's RuntimeWarning), which pytest would
    otherwise collect out of sight."""

    def run(*args) -> Result:
        capfd.readouterr()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                main([str(a) for a in args])
                code = 0
            except SystemExit as exc:
                code = int(exc.code or 0)
        out, err = capfd.readouterr()
        shown = "".join(f"{w.filename}:{w.lineno}: {w.category.__name__}: {w.message}\n" for w in caught)
        err = "".join(line for line in (shown + err).splitlines(keepends=True) if not line.startswith(COMPILING))
        return Result(code, out, err)

    return run


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_corpus_is_large_enough():
    assert len(CASES) >= 40
    assert len({c.name for c in CASES}) == len(CASES)


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_fails_cleanly(case, tmp_path, cli):
    case.setup(tmp_path)
    before = snapshot(tmp_path)
    dirs_before = sorted(str(p) for p in tmp_path.rglob("*") if p.is_dir())
    result = cli(*case.args(tmp_path))
    assert result.code == 2, (result.code, result.out, result.err)
    lines = [line for line in result.err.splitlines() if line.strip()]
    assert "Traceback" not in result.err
    if not result.err.startswith("Usage"):  # usage errors are click's own two-line form
        assert len(lines) == 1, result.err
        for text in case.expect:
            assert text in lines[0], lines[0]
    else:
        assert any(text in result.err for text in case.expect), result.err
    assert snapshot(tmp_path) == before  # no output, no temporary files, inputs byte-identical
    assert sorted(str(p) for p in tmp_path.rglob("*") if p.is_dir()) == dirs_before
