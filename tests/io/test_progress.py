"""Progress: lines per stage and per 10 % off a terminal, bars on one, silence when quiet."""

from __future__ import annotations

import io
import os

import pytest

from lct_opt.io import progress
from lct_opt.io.progress import QUIET_ENV, Stage, Stages


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def _lines(buf: io.StringIO) -> list[str]:
    return buf.getvalue().splitlines()


def test_a_stage_off_a_terminal_writes_a_line_per_ten_percent(monkeypatch):
    monkeypatch.delenv(QUIET_ENV, raising=False)
    buf = io.StringIO()
    with Stage("tune x: CMA-ES", 270, "eval", stream=buf) as st:
        for k in range(1, 301):  # more updates than the total: the count stops at 270
            st.n = k
            st.set_postfix_str('best 1.0000" (exact)', refresh=False)
    lines = _lines(buf)
    # started, 10 % ... 90 %, done: never one per update, never a carriage return
    assert len(lines) == 11
    assert lines[0] == "lct-opt: tune x: CMA-ES: started (270 evals)"
    assert [ln.split(": ")[3].split(" ")[0] for ln in lines[1:-1]] == [
        str(p) for p in range(10, 100, 10)
    ]
    assert lines[-1].startswith("lct-opt: tune x: CMA-ES: done, 270/270 evals")
    assert "\r" not in buf.getvalue()
    assert st.n == 270


def test_jumps_write_one_line_and_an_early_end_says_where_it_stopped(monkeypatch):
    monkeypatch.delenv(QUIET_ENV, raising=False)
    buf = io.StringIO()
    with pytest.raises(KeyboardInterrupt), Stage("ipopt", 60, "eval", stream=buf) as st:
        st.n = 45  # 75 %: one line, not seven
        raise KeyboardInterrupt
    lines = _lines(buf)
    assert len(lines) == 3
    assert "75 % (45/60 evals)" in lines[1]
    assert lines[2].startswith("lct-opt: ipopt: stopped, 45/60 evals")


def test_a_stage_of_unknown_length_writes_every_tenth_update(monkeypatch):
    monkeypatch.delenv(QUIET_ENV, raising=False)
    buf = io.StringIO()
    with Stage("fit", None, "eval", stream=buf) as st:
        for _ in range(25):
            st.update()
    assert len(_lines(buf)) == 1 + 2 + 1  # started, 10, 20, done


def test_quiet_silences_everything_and_reaches_worker_processes(monkeypatch, capsys):
    monkeypatch.delenv(QUIET_ENV, raising=False)
    buf = io.StringIO()
    with progress.quiet():
        assert os.environ[QUIET_ENV] == "1"  # inherited by processes started here
        with Stage("s", 10, stream=buf) as st:
            st.update(10)
        progress.note("compiling")
    assert buf.getvalue() == "" and capsys.readouterr().err == ""
    assert QUIET_ENV not in os.environ
    progress.note("compiling")
    assert capsys.readouterr().err == "lct-opt: compiling\n"


def test_stages_open_one_bar_per_stage(monkeypatch):
    monkeypatch.delenv(QUIET_ENV, raising=False)
    buf = io.StringIO()
    monkeypatch.setattr("sys.stderr", buf)
    with Stages("tune v", {"cma": 4, "ipopt": 2}, "eval") as st:
        for k in range(1, 5):
            st.report("cma", k, "best 2")
        st.report("ipopt", 1, "best 1")
        st.report("score", 3, total=4)
    lines = _lines(buf)
    starts = [ln for ln in lines if ln.endswith(")") and "started" in ln]
    assert starts == [
        "lct-opt: tune v: cma: started (4 evals)",
        "lct-opt: tune v: ipopt: started (2 evals)",
        "lct-opt: tune v: score: started (4 evals)",
    ]
    assert sum("done" in ln for ln in lines) == 3


def test_a_terminal_gets_a_bar_that_ends_where_the_work_ended(monkeypatch):
    monkeypatch.delenv(QUIET_ENV, raising=False)
    term = _Terminal()
    with Stage("bar", 100, "cell", stream=term) as st:
        st.update(40)
        st.set_postfix_str("40 done")
    out = term.getvalue()
    assert "bar" in out and "40/100" in out and "100/100" not in out
    assert "started" not in out  # a bar, not lines
