"""`bench run` under interruption, a full disk, errored episodes and bad input (issue 9).

The interruption tests run `bench` as a subprocess of its own session, as a terminal would, and
send the signal to the whole process group (what Ctrl-C does); they find the worker processes
through /proc and check by pid that none is left behind.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from dfgrasp.bench import results
from dfgrasp.env.instances import ensure_instances
from dfgrasp.bench.results import EPISODES_FILE, read_rows
from dfgrasp.bench.run_folder import create_run_dir, open_run_dir
from dfgrasp.cli import main
from dfgrasp.errors import ConfigError
from dfgrasp.paths import REPO_ROOT
from tests.bench.hermetic import copy_instances, offline_env
from tests.reasoning.conftest import FakeServer

TYPES = ["strawberry", "apple"]
# 2 instances x 2 methods x 10 repeats: long enough on two workers to be stopped mid-run
LONG_TOML = """\
produce = ["strawberry", "apple"]
instances = 1
methods = ["fixed-force", "oracle"]
repeats = 10
"""
LLM_TOML = """\
produce = ["strawberry"]
instances = 1
models = ["gpt4o"]
methods = ["reasoning-only"]
"""


@pytest.fixture(scope="module")
def assets(tmp_path_factory, generated) -> Path:
    """The two types' seed-0 instances with their reference forces measured once."""
    root = tmp_path_factory.mktemp("reliability") / "assets"
    copy_instances(generated, TYPES, root)
    ensure_instances(TYPES, 1, root=root, workers=1, progress=False)
    return root


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    offline_env(monkeypatch, tmp_path)


def _bench(args: list[str], assets: Path, tmp_path: Path, **env: str) -> subprocess.Popen:
    environment = {**os.environ, "PYTHONPATH": str(REPO_ROOT), "DFGRASP_ASSETS_DIR": str(assets),
                   "DFGRASP_CACHE_DIR": str(tmp_path / "cache"), **env}
    return subprocess.Popen([sys.executable, "-m", "dfgrasp.cli", "run", "--no-progress", *args],
                            cwd=tmp_path, env=environment, start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _children(pid: int) -> set[int]:
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"  # a zombie has exited; only its parent's wait() is missing


def _wait_for(condition, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        time.sleep(0.05)


def _started_run(assets: Path, tmp_path: Path, suite_text: str, workers: int, **env: str):
    """A `bench run` that has written its first row (and, with workers, started them)."""
    suite = tmp_path / "suite.toml"
    suite.write_text(suite_text)
    proc = _bench(["--suite", str(suite), "--workers", str(workers), "--out", "runs"],
                  assets, tmp_path, **env)
    runs = tmp_path / "runs"
    _wait_for(lambda: proc.poll() is not None or any(runs.glob(f"*/{EPISODES_FILE}")) and
              any(p.stat().st_size for p in runs.glob(f"*/{EPISODES_FILE}")), 180, "a first row")
    assert proc.poll() is None, proc.communicate()
    (run_dir,) = runs.iterdir()
    return proc, run_dir


@pytest.mark.parametrize(("send", "code"), [
    (lambda pid: os.killpg(pid, signal.SIGINT), 130),  # Ctrl-C reaches the foreground group
    (lambda pid: os.kill(pid, signal.SIGTERM), 143),  # `kill PID` reaches bench alone
], ids=["ctrl-c", "kill"])
def test_a_stopped_parallel_run_exits_with_the_hint_and_no_worker_left(assets, tmp_path, send,
                                                                       code):
    proc, run_dir = _started_run(assets, tmp_path, LONG_TOML, workers=2)
    workers = _children(proc.pid)
    assert len([p for p in workers if _alive(p)]) >= 2  # the two workers
    t0 = time.monotonic()
    send(proc.pid)
    out, err = proc.communicate(timeout=30)
    stopped_s = time.monotonic() - t0
    assert proc.returncode == code, (out, err)
    assert stopped_s < 10, stopped_s
    assert f"interrupted; continue with: bench run --resume runs/{run_dir.name}" in out
    assert "Traceback" not in err and "AttributeError" not in err, err
    _wait_for(lambda: not any(_alive(p) for p in workers), 5, f"workers {workers} to end")
    rows = read_rows(run_dir)
    assert 0 < len(rows) < 40 and all(r.outcome != "error" for r in rows)


def test_a_sigkilled_bench_leaves_no_orphan_worker(assets, tmp_path):
    proc, _ = _started_run(assets, tmp_path, LONG_TOML, workers=2)
    workers = {p for p in _children(proc.pid) if _alive(p)}
    assert len(workers) >= 2
    proc.kill()
    proc.communicate(timeout=30)
    _wait_for(lambda: not any(_alive(p) for p in workers), 10, f"workers {workers} to die")


class HangingServer(FakeServer):
    """Takes every request and answers only after ten minutes."""

    def __init__(self) -> None:
        super().__init__("openai")
        self.hold_s = 600


def test_ctrl_c_while_an_llm_call_waits_stops_within_seconds(assets, tmp_path):
    server = HangingServer()
    try:
        suite = tmp_path / "suite.toml"
        suite.write_text(LLM_TOML)
        proc = _bench(["--suite", str(suite), "--workers", "1", "--out", "runs"], assets,
                      tmp_path, DFGRASP_GPT4O_BASE_URL=server.url, DFGRASP_GPT4O_API_KEY="k")
        _wait_for(lambda: proc.poll() is not None or server.requests, 120, "the LLM request")
        assert proc.poll() is None, proc.communicate()
        t0 = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        server.close()
    assert proc.returncode == 130, (out, err)
    assert time.monotonic() - t0 < 10
    assert "continue with: bench run --resume" in out and "Traceback" not in err, err


def test_a_signal_just_after_a_row_is_written_still_counts_the_row(assets, tmp_path,
                                                                   monkeypatch):
    from dfgrasp.bench.runner import run
    from dfgrasp.bench.suite import Suite

    write = results.EpisodeWriter.write

    def write_then_ctrl_c(self, result):
        write(self, result)
        os.kill(os.getpid(), signal.SIGINT)  # handled here, before the runner counts the row

    monkeypatch.setattr(results.EpisodeWriter, "write", write_then_ctrl_c)
    suite = Suite(produce=tuple(TYPES), instances=1, methods=("fixed-force", "oracle"))
    outcome = run(suite, tmp_path / "run", workers=1, progress=False, asset_root=assets)
    assert outcome.interrupted == signal.SIGINT
    assert outcome.written == len(read_rows(tmp_path / "run")) == 1


def test_a_full_disk_ends_with_one_line_and_keeps_what_was_written(assets, tmp_path, monkeypatch,
                                                                  capsys):
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(assets))
    write = results.EpisodeWriter.write
    count = {"n": 0}

    def fills_up(self, result):
        if count["n"] == 3:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        count["n"] += 1
        write(self, result)

    monkeypatch.setattr(results.EpisodeWriter, "write", fills_up)
    args = ["run", "--produce", "strawberry,apple", "--instances", "1", "--methods",
            "fixed-force,oracle", "--force-laws", "paper,coulomb", "--workers", "1",
            "--no-progress", "--out", str(tmp_path / "runs")]
    assert main(args) == 1
    err = capsys.readouterr().err
    (run_dir,) = (tmp_path / "runs").iterdir()
    assert err.count("\n") == 1 and err.startswith("bench: error: cannot write"), err
    assert "No space left on device" in err
    assert f"continue with: bench run --resume {run_dir}" in err
    assert len(read_rows(run_dir)) == 3
    monkeypatch.setattr(results.EpisodeWriter, "write", write)
    assert main(["run", "--resume", str(run_dir), "--workers", "1", "--no-progress"]) == 0
    # per instance fixed-force once and oracle under each of the two laws: 6 in all
    assert len(read_rows(run_dir)) == 6


def test_ctrl_c_while_the_instances_are_prepared_gives_the_resume_hint(assets, tmp_path,
                                                                       monkeypatch, capsys):
    """The run folder exists once its instances are being made or measured: stopping there
    says how to continue, as stopping during the episodes does, and the resume runs them."""
    from dfgrasp.bench import runner

    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(assets))
    prepare = runner._prepare

    def ctrl_c(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "_prepare", ctrl_c)
    args = ["run", "--produce", "strawberry", "--instances", "1", "--methods", "fixed-force",
            "--workers", "1", "--no-progress", "--out", str(tmp_path / "runs")]
    assert main(args) == 130
    (run_dir,) = (tmp_path / "runs").iterdir()
    assert f"interrupted; continue with: bench run --resume {run_dir}" in capsys.readouterr().out
    assert read_rows(run_dir) == []
    monkeypatch.setattr(runner, "_prepare", prepare)
    assert main(["run", "--resume", str(run_dir), "--workers", "1", "--no-progress"]) == 0
    assert len(read_rows(run_dir)) == 1


def test_errored_episodes_exit_1_with_their_messages_unless_allowed(assets, tmp_path, monkeypatch,
                                                                    capsys):
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(assets))
    from dfgrasp.bench import episodes

    def broken(*args, **kwargs):
        raise RuntimeError("the gripper fell off")

    monkeypatch.setattr(episodes, "run_policy", broken)
    args = ["run", "--produce", "strawberry", "--instances", "1", "--methods",
            "fixed-force,oracle", "--workers", "1", "--no-progress", "--out", str(tmp_path / "r")]
    assert main(args) == 1
    out = capsys.readouterr().out
    (run_dir,) = (tmp_path / "r").iterdir()
    n = len(read_rows(run_dir))
    assert n >= 2 and all(r.outcome == "error" for r in read_rows(run_dir))
    assert f"ERRORS: {n} episode(s) ended as error; 1 distinct message(s), the first:\n" \
           "  internal error: RuntimeError: the gripper fell off\n" in out
    assert f"exit status 1: {n} episode(s) ended as error (--allow-errors accepts them)" in out
    assert main([*args, "--allow-errors"]) == 0
    assert f"ERRORS: {n} episode(s)" in capsys.readouterr().out


def _toml(tmp_path: Path, text: str | bytes) -> str:
    path = tmp_path / "bad.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return str(path)


def _suite(text: str):
    """The arguments of a run of a suite file holding ``text``."""
    return lambda tmp_path: ["--suite", _toml(tmp_path, text)]


BAD_RUNS = {
    "unknown detector": (lambda t: ["--suite", _toml(t, '[perception]\ndetector = "eyes"\n')],
                         "unknown detector 'eyes'; known: segmentation"),
    "unknown estimator": (lambda t: ["--suite", _toml(t, '[method_settings]\nestimator = "x"\n')],
                          "unknown volume estimator 'x'; known: obb"),
    "zero image width": (lambda t: ["--suite", _toml(t, "[perception]\nwidth = 0\n")],
                         "[perception] width = 0: must be >= 1"),
    "negative tolerance": (lambda t: ["--suite", _toml(
        t, "[tolerances.berries]\nlower = -0.1\nupper = 0.5\n")],
        "[tolerances.berries] lower = -0.1: must be >= 0 and <= 1"),
    "partial tolerance": (lambda t: ["--suite", _toml(t, "[tolerances.berries]\nlower = 0.1\n")],
                          "[tolerances.berries] upper: missing; required: lower, upper"),
    "nan tolerance": (lambda t: ["--suite", _toml(
        t, "[tolerances.berries]\nlower = 0.1\nupper = nan\n")],
        "[tolerances.berries] upper = nan: must be a finite number >= 0"),
    "non-utf8 suite": (lambda t: ["--suite", _toml(t, b"name = '\xff\xfe'\n")],
                       "is not valid TOML (UTF-8 text)"),
    "unreadable suite": (lambda t: ["--suite", str((t / "dir.toml").mkdir() or t / "dir.toml")],
                         "cannot read config file"),
    "out is a file": (lambda t: ["--out", str((t / "f").write_text("x") and t / "f")],
                      "not a folder); set --out to a folder you can write to"),
    "empty produce": (lambda t: ["--suite", _toml(t, "produce = []\n")],
                      "produce = [] names nothing"),
    "empty methods": (lambda t: ["--suite", _toml(t, "methods = []\n")],
                      "methods = [] names nothing"),
    "repeated in a suite": (lambda t: ["--suite", _toml(t, 'produce = ["apple", "apple"]\n')],
                            "produce = [\"apple\", \"apple\"]: names apple more than once"),
    "suite name escapes": (lambda t: ["--suite", _toml(t, 'name = "../../x"\n')],
                           "suite name '../../x' names the run folder"),
    "negative slip tolerance": (_suite("[execution]\nslip_tolerance_m = -1\n"),
                                "[execution] slip_tolerance_m = -1: must be > 0"),
    "zero timestep": (_suite("[execution]\ntimestep_s = 0\n"),
                      "[execution] timestep_s = 0: must be > 0"),
    "negative hold": (_suite("[execution]\nhold_s = -1\n"), "[execution] hold_s = -1: must be >= 0"),
    "negative lift": (_suite("[execution]\nlift_m = -0.5\n"),
                      "[execution] lift_m = -0.5: must be >= 0"),
    "true for a count": (_suite("instances = true\n"), "instances = true: must be an integer >= 1"),
    "zero llm attempts": (_suite("[llm]\nattempts = 0\n"), "[llm] attempts = 0: must be >= 1"),
    "address without ray": (_suite('[executor]\naddress = "h:1"\n'),
                            "[executor] a Ray address (h:1) needs the ray executor"),
    "deformable rigid-only": (lambda t: ["--deformable", "--produce", "apple,banana"],
                              "banana has no deformable variant; those that do: grape"),
    "repeated in a suite's methods": (_suite('methods = ["oracle", "oracle"]\n'), "methods = [\"oracle\", \"oracle\"]: names oracle more than once"),
}


def test_every_bad_setting_of_a_suite_is_named_on_its_own_line(tmp_path, capsys):
    suite = _toml(tmp_path, "[execution]\nslip_tolerance_m = -1\ntimestep_s = 0\n"
                            "hold_s = -1\nlift_m = -0.5\n")
    assert main(["run", "--suite", suite, "--out", str(tmp_path / "runs")]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert sorted(lines) == [f"bench: error: {suite}: [execution] {problem}" for problem in (
        "hold_s = -1: must be >= 0", "lift_m = -0.5: must be >= 0",
        "slip_tolerance_m = -1: must be > 0", "timestep_s = 0: must be > 0")]
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("case", BAD_RUNS, ids=list(BAD_RUNS))
def test_bad_settings_are_refused_before_any_work(case, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    make_args, message = BAD_RUNS[case]
    args = make_args(tmp_path)
    out = args[args.index("--out") + 1] if "--out" in args else str(tmp_path / "runs")
    assert main(["run", "--no-progress", *args, *(["--out", out] if "--out" not in args
                                                   else [])]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bench: error: ") and message in err, err
    assert not Path(out).is_dir()  # no run folder, no folder of run folders
    assert not (tmp_path / "default-assets").exists()  # and no instance generated


def test_resume_refuses_suite_and_out(tmp_path, capsys, synthetic_run):
    for flag in (["--suite", "smoke"], ["--out", "x"], ["--methods", "oracle"]):
        assert main(["run", "--resume", str(synthetic_run), *flag]) == 2
        err = capsys.readouterr().err
        assert f"drop {flag[0]}" in err, err


@pytest.mark.parametrize("flag", ["--methods", "--produce", "--models", "--force-laws"])
def test_an_empty_name_list_on_the_command_line_is_a_usage_error(flag, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["run", flag, " , "])
    assert exc.value.code == 2
    assert "names nothing" in capsys.readouterr().err


def test_run_folders_are_unique_and_created_exclusively(tmp_path):
    made = [create_run_dir(tmp_path, "smoke") for _ in range(3)]  # within the same second
    assert len(set(made)) == 3 and all(p.is_dir() for p in made)
    assert sorted(p.name for p in made)[1].endswith(("-smoke-2", "-smoke-3"))
    (tmp_path / "taken").mkdir()
    (tmp_path / "taken" / "notes.txt").write_text("mine")
    with pytest.raises(ConfigError, match="is not a run folder"):
        open_run_dir(tmp_path / "taken")


def _torn(run_dir: Path) -> Path:
    lines = (run_dir / EPISODES_FILE).read_bytes().splitlines(keepends=True)
    kept = lines[:2] + [b"{not json\n", b"\xff\xfe binary\n", b"[1, 2]\n"] + lines[2:-3] \
        + [lines[0], lines[-3][:40]]
    (run_dir / EPISODES_FILE).write_bytes(b"".join(kept))
    return run_dir


def test_report_of_a_torn_run_says_what_is_missing_and_unreadable(synthetic_run, capsys):
    total = len(read_rows(synthetic_run))
    _torn(synthetic_run)
    assert main(["report", str(synthetic_run)]) == 0
    out = capsys.readouterr().out
    md = (synthetic_run / "report" / "summary.md").read_text()
    for text in (out, md):
        assert f"INCOMPLETE: {total - 3} of {total} expected episodes, 3 missing" in text
        assert "4 unreadable line(s) of episodes.jsonl (line 3, 4, 5, " in text
        assert f"continue with `bench run --resume {synthetic_run}`" in text
        assert "REPEATED: line" in text
    assert f"complete: {total} of {total}" not in out
    assert main(["compare", str(synthetic_run), str(synthetic_run)]) == 0
    assert f"INCOMPLETE: {total - 3} of {total} expected episodes" in capsys.readouterr().out


def test_check_refuses_empty_or_nan_baselines_and_incomplete_runs(synthetic_run, tmp_path, capsys):
    baseline = tmp_path / "b.json"
    assert main(["check", str(synthetic_run), "--baseline", str(baseline), "--write"]) == 0
    good = baseline.read_text()
    cases = {
        '{"schema_version": 1, "entries": []}': "has no entries",
        good.replace('"hit_rate": 1.0', '"hit_rate": NaN', 1): "must be a number in [0, 1]",
        good.replace('"success_rate": 1.0', '"success_rate": "high"', 1): "got 'high'",
        "[1, 2]": "must hold a JSON object, got list",
        "\x00\x01binary": "is not valid JSON",
    }
    for text, message in cases.items():
        assert text != good
        baseline.write_text(text)
        assert main(["check", str(synthetic_run), "--baseline", str(baseline)]) == 2
        err = capsys.readouterr().err
        assert str(baseline) in err and message in err, (text[:80], err)
    baseline.write_bytes(b"\xff\xfe")
    assert main(["check", str(synthetic_run), "--baseline", str(baseline)]) == 2
    assert "is not UTF-8 text" in capsys.readouterr().err
    baseline.write_text(good)
    _torn(synthetic_run)
    assert main(["check", str(synthetic_run), "--baseline", str(baseline), "--write"]) == 2
    err = capsys.readouterr().err
    assert "is not a complete run, so it cannot be a baseline" in err and "3 missing" in err
    assert baseline.read_text() == good


@pytest.mark.parametrize(("text", "message"), [
    ("[]", "must hold a JSON object, got list"),
    ('{"suite": 5}', "suite must be a JSON dict, got 5"),
    ('{"suite": {}, "episodes_expected": "ten"}', "episodes_expected must be a JSON int"),
    ('{"created": "x"}', "lacks its suite"),
    ('{"suite": {"seed": "zero"}}', 'seed = "zero": must be an integer >= 0'),
    ("\x00\x01\x02", "is not valid JSON"),
])
def test_malformed_run_json_is_named_not_a_traceback(synthetic_run, capsys, text, message):
    (synthetic_run / "run.json").write_text(text)
    for command in (["report", str(synthetic_run)], ["compare", str(synthetic_run),
                                                     str(synthetic_run)],
                    ["run", "--resume", str(synthetic_run)]):
        assert main(command) == 2
        err = capsys.readouterr().err
        assert f"{synthetic_run}/run.json" in err and message in err, (command, err)


@pytest.mark.parametrize(("change", "message"), [
    (lambda m: m.update(mass_kg="heavy"), "mass_kg has the wrong type"),
    (lambda m: m.update(visual_parts=[5]), "is malformed"),
    (lambda m: m.update(seed=1.5), "seed has the wrong type"),
])
def test_malformed_meta_json_names_the_file(assets, tmp_path, change, message):
    import json

    import shutil

    from dfgrasp.errors import AssetError
    from dfgrasp.produce.store import load_instance

    inst = tmp_path / "apple-000"
    shutil.copytree(assets / "apple" / "apple-000", inst)
    meta = json.loads((inst / "meta.json").read_text())
    change(meta)
    (inst / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(AssetError, match=message) as exc:
        load_instance(inst)
    assert str(inst / "meta.json") in str(exc.value)
    for text, why in (("[1]", "must hold a JSON object"), ("\xff", "is not UTF-8")):
        (inst / "meta.json").write_bytes(text.encode("latin-1"))
        with pytest.raises(AssetError, match=why):
            load_instance(inst)


def test_a_task_that_fails_in_a_worker_becomes_its_rows_and_the_pool_goes_on(tmp_path):
    from dfgrasp.bench.episodes import InstanceTask
    from dfgrasp.jobs.executor import ProcessPool, TaskFailed

    pool = ProcessPool(2)
    tasks = [InstanceTask(tmp_path / f"gone-{i}", "test", (), SimpleNamespace()) for i in range(3)]
    for task in tasks:
        pool.submit(task)
    got = list(pool.results())
    assert [type(g) for g in got] == [TaskFailed] * 3
    assert sorted(g.task.instance_dir.name for g in got) == ["gone-0", "gone-1", "gone-2"]
    assert all("does not exist" in g.reason for g in got)
