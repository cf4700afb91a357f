"""Faults as tests: signals, concurrent writers, failed and full writes, unusable folders.

A folder must always hold one consistent result (every file listed in its
``manifest.json`` with its sha256, ``plan.json`` and ``report.json`` stamped with the
manifest's run id) or, after any fault, exactly the previous one (byte for byte), with
no temporary folder left beside it. Exit codes: 2 bad input or unusable ``--out``,
70 internal error, 74 write failure, 75 folder busy, 130 SIGINT, 143 SIGTERM.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import types
from collections.abc import Callable
from pathlib import Path

import pytest
import yaml

import planner
from planner import interrupts
from planner.cli import main
from planner.commands import simulate as simulate_command
from planner.output import OutputSet

REPO = Path(__file__).resolve().parent.parent


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _siblings(folder: Path) -> list[str]:
    """What lies beside the folder besides the folder itself and its lock file."""
    return sorted(
        p.name
        for p in folder.parent.iterdir()
        if p.name not in (folder.name, f".{folder.name}.lock")
    )


def assert_consistent(folder: Path) -> dict:
    """Every file is in the manifest with its size and sha256, and the ids agree."""
    manifest = json.loads((folder / "manifest.json").read_text())
    listed = {f["name"]: f for f in manifest["files"]}
    present = sorted(p.name for p in folder.iterdir() if p.name != "manifest.json")
    assert sorted(listed) == present
    for name, entry in listed.items():
        data = (folder / name).read_bytes()
        assert entry["bytes"] == len(data), name
        assert entry["sha256"] == hashlib.sha256(data).hexdigest(), name
    if "report.json" in listed:
        report = json.loads((folder / "report.json").read_text())
        assert report["run_id"] == manifest["run_id"]
        if "plan.json" in listed:
            assert report["plan_sha256"] == listed["plan.json"]["sha256"]
            plan = json.loads((folder / "plan.json").read_text())
            assert report["plan_run_id"] == plan["run_id"]
    elif "plan.json" in listed:
        assert json.loads((folder / "plan.json").read_text())["run_id"] == manifest["run_id"]
    return manifest


@pytest.fixture(autouse=True)
def ctrl_c_not_ignored():
    """SIGINT with Python's own handler during each test, as in a terminal: a test suite
    started as a shell's background job inherits SIGINT ignored, which a command keeps
    (planner.interrupts.handle_signals), so the interrupt tests saw no interrupt there."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


@pytest.fixture(scope="module")
def good_run(tmp_path_factory) -> Path:
    """A verified ``run`` of the spanning-rectangle tunnel (N = 10), to be copied."""
    out = tmp_path_factory.mktemp("good") / "out"
    assert main(["run", "paper-tunnel-rectangle", "--out", str(out), "--quiet"]) == 0
    return out


@pytest.fixture
def previous(good_run: Path, tmp_path: Path) -> Path:
    out = tmp_path / "out"
    shutil.copytree(good_run, out)
    return out


# --- in-process faults -------------------------------------------------------------------


def test_run_stamps_one_run_id_on_the_whole_set(previous: Path) -> None:
    manifest = assert_consistent(previous)
    assert manifest["command"] == "run"
    plan = json.loads((previous / "plan.json").read_text())
    assert plan["run_id"] == manifest["run_id"] == manifest["plan_run_id"]


def test_a_failed_plan_after_a_good_run_leaves_no_stale_report(
    previous: Path, capsys: pytest.CaptureFixture
) -> None:
    code = main(["run", "radius-too-large", "--out", str(previous)])
    assert code == 1
    assert "nothing simulated" in capsys.readouterr().out
    names = sorted(p.name for p in previous.iterdir())
    assert names == ["manifest.json", "plan.json", "plan.png"]  # no report.json, no plan.csv
    assert json.loads((previous / "plan.json").read_text())["status"] == "infeasible"
    assert_consistent(previous)
    assert _siblings(previous) == []


def test_simulate_into_the_plan_folder_keeps_the_plan_and_replaces_its_own(
    previous: Path, capsys: pytest.CaptureFixture
) -> None:
    before = _snapshot(previous)
    plan_id = json.loads(before["plan.json"])["run_id"]
    (previous / "notes.txt").write_text("the user's own file")
    code = main(
        ["simulate", "paper-tunnel-rectangle", "--plan", str(previous / "plan.json"),
         "--out", str(previous), "--quiet"]
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err
    after = _snapshot(previous)
    for name in ("plan.json", "plan.csv", "plan.png"):
        assert after[name] == before[name], name  # the plan's files, byte for byte
    assert after["notes.txt"] == b"the user's own file"
    manifest = assert_consistent(previous)
    assert manifest["command"] == "simulate" and manifest["plan_run_id"] == plan_id
    assert manifest["run_id"] != plan_id
    assert json.loads(after["report.json"])["run_id"] == manifest["run_id"]


def test_an_interrupt_in_the_simulation_keeps_the_previous_set(
    previous: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    before = _snapshot(previous)
    real_track = simulate_command.track

    def track_then_ctrl_c(*args, **kwargs):
        result = real_track(*args, **kwargs)
        signal.raise_signal(signal.SIGINT)  # a real signal to this process, mid-run
        return result

    monkeypatch.setattr(simulate_command, "track", track_then_ctrl_c)
    code = main(["run", "paper-tunnel-rectangle", "--out", str(previous)])
    assert code == 130
    assert capsys.readouterr().err == f"swarmplan: interrupted; {previous} left as it was\n"
    assert _snapshot(previous) == before
    assert _siblings(previous) == []


def test_an_interrupt_the_solver_swallows_stops_before_the_next_solve(
    previous: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    # CasADi runs Python's signal handler during an IPOPT solve and swallows the
    # exception it raises (the solve returns NonIpopt_Exception_Thrown); the signal
    # is raised once more shortly after, so the next solve (here: 60 s of work) stops.
    before = _snapshot(previous)
    solves = []

    def next_solve(name: str) -> None:
        solves.append(name)
        time.sleep(60.0)
        solves.append("finished")

    def swallowing_plan(scenario):
        try:
            signal.raise_signal(signal.SIGINT)
        except KeyboardInterrupt:
            pass
        next_solve(scenario.name)

    monkeypatch.setattr(planner, "plan", swallowing_plan)
    assert main(["plan", "paper-tunnel-rectangle", "--out", str(previous)]) == 130
    assert solves == ["paper-tunnel-rectangle"]
    assert capsys.readouterr().err == f"swarmplan: interrupted; {previous} left as it was\n"
    assert _snapshot(previous) == before
    assert _siblings(previous) == []


def test_a_signal_after_the_handlers_are_restored_leaves_the_callers_handler(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    """A signal that escapes once the command's handlers are put back (here: raised as
    the block ends) is still an interrupt, and the caller's own SIGINT handler is there
    afterwards: the clean-up used to leave SIGINT ignored for the rest of the process,
    so a later command in it (a test, a notebook) could not be stopped with Ctrl-C."""
    import contextlib

    @contextlib.contextmanager
    def late_signal():
        yield
        raise interrupts.Interrupted(signal.SIGINT)

    def callers_handler(signum, frame):  # pragma: no cover - never called
        raise AssertionError

    monkeypatch.setattr(interrupts, "handle_signals", late_signal)
    old = signal.signal(signal.SIGINT, callers_handler)
    try:
        assert main(["--version"]) == 130
        assert signal.getsignal(signal.SIGINT) is callers_handler
        assert signal.getsignal(signal.SIGTERM) is not signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old)
    assert "interrupted" in capsys.readouterr().err


def test_an_interrupt_swallowed_twice_is_still_an_interrupt(
    previous: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    # Every raise swallowed, around a real solve that then succeeds: the recorded
    # signal still makes it an interrupt, and nothing is written.
    before = _snapshot(previous)
    real_plan = planner.plan

    def swallowing_plan(scenario):
        try:
            signal.raise_signal(signal.SIGTERM)
        except KeyboardInterrupt:
            pass
        while True:
            try:
                return real_plan(scenario)
            except KeyboardInterrupt:
                continue

    monkeypatch.setattr(planner, "plan", swallowing_plan)
    assert main(["plan", "paper-tunnel-rectangle", "--out", str(previous)]) == 143
    # Where the repeat (10 ms later) lands inside IPOPT, which depends on the load,
    # CasADi writes its own warning first: one line, nothing else.
    *casadi, last = capsys.readouterr().err.splitlines()
    assert last == f"swarmplan: interrupted; {previous} left as it was"
    assert all(re.match(r"CasADi - .*KeyboardInterruptException", line) for line in casadi)
    assert len(casadi) <= 1
    assert _snapshot(previous) == before
    assert _siblings(previous) == []


def test_a_user_requested_stop_is_an_interrupt_not_a_solver_failure(
    previous: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    before = _snapshot(previous)
    stopped = types.SimpleNamespace(solver={"return_status": "User_Requested_Stop"}, corridor={})
    monkeypatch.setattr(planner, "plan", lambda scenario: stopped)
    assert main(["run", "paper-tunnel-rectangle", "--out", str(previous)]) == 130
    assert capsys.readouterr().err.endswith("left as it was\n")
    assert _snapshot(previous) == before


def test_a_full_disk_mid_set_keeps_the_previous_set(
    previous: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    before = _snapshot(previous)

    def disk_full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    # plot_robots is written after tracking.csv, robots.npz, report.json: mid-set.
    monkeypatch.setattr(simulate_command, "plot_robots", disk_full)
    code = main(["run", "paper-tunnel-rectangle", "--out", str(previous)])
    err = capsys.readouterr().err
    assert code == 74
    assert err == (
        f"swarmplan: cannot write the outputs of {previous}: No space left on device; "
        f"{previous} left as it was\n"
    )
    assert _snapshot(previous) == before
    assert _siblings(previous) == []


def test_a_busy_folder_is_refused_before_any_work(
    previous: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    before = _snapshot(previous)
    monkeypatch.setattr(planner, "plan", _must_not_run)
    with OutputSet(previous, "test"):  # another writer holds the lock
        code = main(["run", "paper-tunnel-rectangle", "--out", str(previous)])
    err = capsys.readouterr().err
    assert code == 75
    assert err == (
        f"swarmplan: --out: {previous} is being written by another swarmplan (process "
        f"{os.getpid()}); wait for it to finish or choose another folder\n"
    )
    assert _snapshot(previous) == before


def _must_not_run(*args, **kwargs):
    raise AssertionError("planned although the output folder was unusable")


@pytest.mark.parametrize(
    ("out", "message"),
    [
        ("file/sub", "--out: expected a folder, got {out} under the file {file}"),
        ("file", "--out: expected a folder, got the file {out}"),
        ("", "--out: expected a folder of its own, got '' (the working folder"),
        (".", "--out: expected a folder of its own, got . (the working folder"),
        ("x" * 300, "--out: expected folder names of at most 255 bytes, got xxxx"),
    ],
)
def test_an_unusable_out_fails_in_one_line_before_any_work(
    out: str,
    message: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture,
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("a file")
    monkeypatch.setattr(planner, "plan", _must_not_run)
    code = main(["plan", "paper-tunnel-rectangle", "--out", out])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("swarmplan: " + message.format(out=out, file=tmp_path / "file"))
    assert err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]
    assert (tmp_path / "file").read_text() == "a file"


def test_a_300_character_name_without_out_fails_before_any_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    doc = yaml.safe_load((REPO / "scenarios" / "paper-tunnel-rectangle.yaml").read_text())
    doc["name"] = "n" * 300
    (tmp_path / "long.yaml").write_text(yaml.safe_dump(doc))
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(planner, "plan", _must_not_run)
    code = main(["plan", "long.yaml"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("swarmplan: --out: expected folder names of at most 255 bytes, got nnn")
    assert f"in out/{'n' * 300}" in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists() or list((tmp_path / "out").iterdir()) == []


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_parent_fails_before_any_work(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    parent = tmp_path / "ro"
    parent.mkdir()
    parent.chmod(0o555)
    monkeypatch.setattr(planner, "plan", _must_not_run)
    try:
        code = main(["plan", "paper-tunnel-rectangle", "--out", str(parent / "o")])
    finally:
        parent.chmod(0o755)
    assert code == 2
    assert capsys.readouterr().err.startswith(f"swarmplan: --out: cannot write in {parent}")


@pytest.mark.parametrize("errno_code", [errno.EROFS, errno.EACCES])
def test_a_parent_that_refuses_writes_fails_before_any_work_even_as_root(
    errno_code: int,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture,
) -> None:
    # The read-only test above cannot run as root (root writes into 0o555 folders); a
    # read-only file system refuses root too. Its refusal is simulated where the lock
    # file is created, the first write in the parent.
    parent = tmp_path / "ro"
    parent.mkdir()
    real_open = os.open

    def refusing_open(path, flags, *args, **kwargs):
        if Path(path).parent == parent and flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT):
            raise OSError(errno_code, os.strerror(errno_code), str(path))
        return real_open(path, flags, *args, **kwargs)

    monkeypatch.setattr(os, "open", refusing_open)
    monkeypatch.setattr(planner, "plan", _must_not_run)
    code = main(["plan", "paper-tunnel-rectangle", "--out", str(parent / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert err == f"swarmplan: --out: cannot write in {parent}: {os.strerror(errno_code)}\n"
    assert list(parent.iterdir()) == []


def test_a_read_only_folder_fails_before_any_work_even_as_root(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("kept")
    real_access = os.access
    monkeypatch.setattr(
        os, "access", lambda p, mode, **kw: Path(p) != out and real_access(p, mode, **kw)
    )
    monkeypatch.setattr(planner, "plan", _must_not_run)
    code = main(["plan", "paper-tunnel-rectangle", "--out", str(out)])
    assert code == 2
    assert capsys.readouterr().err == (
        f"swarmplan: --out: expected a writable folder, got the read-only {out}\n"
    )
    assert [p.name for p in out.iterdir()] == ["keep.txt"]


_NOT_AN_OBJECT = "expected a JSON object (a plan.json of 'swarmplan plan') in {p}, got a JSON"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("[1, 2, 3]", _NOT_AN_OBJECT + " array"),
        ('"plan"', _NOT_AN_OBJECT + " string"),
        ("{not json", "expected JSON in {p}, got invalid JSON: "),
        ("{}", "expected a plan.json of 'swarmplan plan', got {p}: plan.format: expected"),
        (None, "expected a plan.json file, got '{p}' (not found)"),
    ],
)  # fmt: skip
def test_a_bad_plan_file_is_one_line_and_exit_2(
    content: str | None, message: str, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    path = tmp_path / "plan.json"
    if content is not None:
        path.write_text(content)
    out = tmp_path / "sim"
    code = main(["simulate", "paper-tunnel-rectangle", "--plan", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("swarmplan: --plan: " + message.format(p=path)), err
    assert err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["plan.json"][: content is not None]


def test_an_internal_error_is_one_line_with_its_own_code(
    previous: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    before = _snapshot(previous)

    def broken(scenario):
        raise ZeroDivisionError("float division by zero")

    monkeypatch.setattr(planner, "plan", broken)
    monkeypatch.delenv("SWARMPLAN_DEBUG", raising=False)
    assert main(["run", "paper-tunnel-rectangle", "--out", str(previous)]) == 70
    assert capsys.readouterr().err == (
        "swarmplan: internal error: ZeroDivisionError: float division by zero (a bug in "
        "swarmplan; rerun with SWARMPLAN_DEBUG=1 for the traceback)\n"
    )
    assert _snapshot(previous) == before and _siblings(previous) == []
    monkeypatch.setenv("SWARMPLAN_DEBUG", "1")
    with pytest.raises(ZeroDivisionError):
        main(["run", "paper-tunnel-rectangle", "--out", str(previous)])
    assert _snapshot(previous) == before and _siblings(previous) == []


# --- real signals and a real second process ----------------------------------------------


def _slow_scenario(tmp_path: Path) -> Path:
    """The Fig. 2 tunnel with 100 intervals per phase: a solve of several seconds."""
    doc = yaml.safe_load((REPO / "scenarios" / "paper-tunnel-ellipse.yaml").read_text())
    doc["name"] = "slow-tunnel"
    doc["planner"]["intervals_per_phase"] = 100
    path = tmp_path / "slow.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _start(*args: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO), OMP_NUM_THREADS="1")
    env.pop("SWARMPLAN_DEBUG", None)
    return subprocess.Popen(
        [sys.executable, "-m", "planner.cli", *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # A shell starts background jobs with SIGINT ignored; the CLI keeps an ignored
        # SIGINT ignored, so give the child the default disposition explicitly.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )


def _wait_until(proc: subprocess.Popen, what: str, condition: Callable[[], bool]) -> None:
    deadline = time.monotonic() + 300
    while not condition():
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the process ended (code {proc.returncode}) before {what}: {err}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no {what} after 300 s")
        time.sleep(0.02)


def _staging_exists(out: Path) -> bool:
    return any(p.name.startswith(f".{out.name}.tmp-") for p in out.parent.iterdir())


def _in_the_solver(proc: subprocess.Popen) -> bool:
    """IPOPT is loaded when the solver is created, just before the solve."""
    try:
        return "ipopt" in Path(f"/proc/{proc.pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="needs /proc to see the solve")
@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_during_the_solve_keeps_the_previous_set(
    signum: int, code: int, previous: Path, tmp_path: Path
) -> None:
    before = _snapshot(previous)
    proc = _start("plan", str(_slow_scenario(tmp_path)), "--out", str(previous))
    _wait_until(proc, "the temporary folder", lambda: _staging_exists(previous))
    _wait_until(proc, "the solver", lambda: _in_the_solver(proc))
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == code, err
    assert out == ""
    assert "Traceback" not in err
    assert err.splitlines()[-1] == f"swarmplan: interrupted; {previous} left as it was"
    assert _snapshot(previous) == before
    assert _siblings(previous) == ["slow.yaml"]


@pytest.mark.slow
def test_two_concurrent_runs_into_one_folder(previous: Path, tmp_path: Path) -> None:
    first = _start("run", str(_slow_scenario(tmp_path)), "--out", str(previous), "--quiet")
    _wait_until(first, "the temporary folder", lambda: _staging_exists(previous))
    second = _start("run", "paper-tunnel-ellipse", "--out", str(previous), "--quiet")
    _, err2 = second.communicate(timeout=300)
    assert second.returncode == 75
    assert err2 == (
        f"swarmplan: --out: {previous} is being written by another swarmplan (process "
        f"{first.pid}); wait for it to finish or choose another folder\n"
    )
    _, err1 = first.communicate(timeout=600)
    assert first.returncode == 0, err1
    manifest = assert_consistent(previous)
    assert manifest["command"] == "run"
    assert json.loads((previous / "plan.json").read_text())["scenario"] == "slow-tunnel"
    assert json.loads((previous / "plan.json").read_text())["name"] == "slow-tunnel"
    assert _siblings(previous) == ["slow.yaml"]


def test_handlers_are_restored_after_a_command() -> None:
    before = signal.getsignal(signal.SIGTERM)
    assert main(["list"]) == 0
    assert signal.getsignal(signal.SIGTERM) is before
    assert interrupts.pending() is None


def test_a_signal_during_the_swap_is_held_until_the_set_is_in(
    previous: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    # SIGTERM while the folders are swapped: the swap completes, then the signal is
    # handled, and the message says the new set was written.
    real_rename = os.rename
    calls = []

    def rename_with_a_signal(a, b):
        if not calls:
            signal.raise_signal(signal.SIGTERM)  # blocked: held back until the swap ends
        calls.append((a, b))
        return real_rename(a, b)

    monkeypatch.setattr("planner.output._exchange", lambda a, b: False)  # the two renames
    monkeypatch.setattr(os, "rename", rename_with_a_signal)
    code = main(["plan", "paper-tunnel-rectangle", "--out", str(previous)])
    assert code == 143
    assert capsys.readouterr().err == f"swarmplan: interrupted after {previous} was written\n"
    assert len(calls) == 2
    manifest = assert_consistent(previous)
    assert manifest["command"] == "plan" and not (previous / "report.json").exists()
    assert _siblings(previous) == []
