"""The vision methods through `bench run`, against loopback vision models.

One run: an apple and a banana in the clutter scene (each the other's distractor), `vlm` and
`paper-vlm` under the deligrasp law, with gpt4o pointed at ``SeeingServer`` (it decodes every
image it is sent and states a mass from the item's pixel count) and qwen2.5-vl-7b at one that
rejects images. It shows that each episode sent the crop of its own target (red for the apple,
yellow and elongated for the banana) at 512 px on its long side, that the row's mass is what
the server read off that crop, that the log names each image by its SHA-256 with its PNG
stored once, that image tokens are counted and priced, that the recording shows the crop,
that no prompt carries a true number (the leakage scan of tests/bench/test_leakage.py), that
a rejected image is an `error` row saying so, and that neither the key nor the image payload
reaches anything the run writes or prints. Then the refusals before a run: a text-only model,
an image size out of range.
"""

from __future__ import annotations

import base64
import contextlib
import hashlib
import io
from types import SimpleNamespace

import numpy as np
import pytest

from dfgrasp.bench import runner
from dfgrasp.bench.results import CALLS_FILE, IMAGES_DIR, read_calls, read_rows
from dfgrasp.bench.run_folder import read_run_json
from dfgrasp.cli import main
from dfgrasp.jobs.executor import InProcess
from tests.bench.hermetic import copy_instances, offline_env
from tests.bench.test_leakage import _stand_in_reference_forces, scan_run
from tests.bench.test_secrets import scan
from tests.reasoning.conftest import FakeServer, SeeingServer

KEY = "sk-planted-VISION-0123456789abcdef"
PRODUCE = ("apple", "banana")
METHODS = ("paper-vlm", "vlm")
SEES, BLIND = "gpt4o", "qwen2.5-vl-7b"  # served by a SeeingServer, and by one that rejects images
PRICE_IN, PRICE_OUT = 2.50, 10.00  # gpt4o's, USD per million tokens (models.toml)


def _run(root, *args: str) -> tuple[int, str]:
    """`bench run` with the output it printed, from this process and its workers' relays."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
        code = main(["run", "--no-progress", "--produce", ",".join(PRODUCE), "--instances", "1",
                     "--out", str(root / "runs"), "--workers", "1", *args])
    return code, printed.getvalue()


@pytest.fixture(scope="module")
def vision_run(tmp_path_factory, generated):
    root = tmp_path_factory.mktemp("vision")
    server, blind = SeeingServer(), SeeingServer(rejects=True)
    try:
        with pytest.MonkeyPatch.context() as mp:
            offline_env(mp, root)
            _stand_in_reference_forces(copy_instances(generated, list(PRODUCE), root / "assets"))
            mp.setenv("DFGRASP_ASSETS_DIR", str(root / "assets"))
            mp.setenv("DFGRASP_GPT4O_BASE_URL", server.url)
            mp.setenv("DFGRASP_GPT4O_API_KEY", KEY)
            mp.setenv("DFGRASP_QWEN2_5_VL_7B_BASE_URL", blind.url)
            # in this process: worker processes (tested with remote models elsewhere) would
            # cost more to start than the episodes take
            mp.setattr(runner, "executor_for", lambda *args, **kwargs: InProcess())
            code, printed = _run(root, "--methods", ",".join(METHODS), "--models",
                                 f"{SEES},{BLIND}", "--force-laws", "deligrasp", "--scene",
                                 "clutter", "--record")
    finally:
        server.close()
        blind.close()
    (run_dir,) = (root / "runs").iterdir()
    rows = {r.key: r for r in read_rows(run_dir)}
    return SimpleNamespace(root=root, code=code, printed=printed, server=server, blind=blind,
                           run_dir=run_dir, rows=rows, calls=read_calls(run_dir),
                           seen={k: r for k, r in rows.items() if r.model == SEES})


@pytest.fixture(autouse=True)
def env(monkeypatch, tmp_path):
    offline_env(monkeypatch, tmp_path)


def _image_of(call: dict) -> dict:
    user = next(m for m in call["messages"] if m["role"] == "user")
    (image,) = user["images"]
    return image


def _item_colour(rgb: np.ndarray) -> np.ndarray:
    """Mean RGB of the pixels the server counts as the item."""
    border = np.concatenate([rgb[0], rgb[-1], rgb[:, 0], rgb[:, -1]]).astype(float)
    item = np.linalg.norm(rgb.astype(float) - np.median(border, axis=0), axis=-1) > 60
    return rgb[item].mean(axis=0)


def _sent(server: SeeingServer) -> dict[str, np.ndarray]:
    """SHA-256 of each PNG the server was sent -> the RGB it decoded."""
    return {hashlib.sha256(data).hexdigest(): rgb
            for rgb, data in zip(server.images, server.encoded)}


def test_every_episode_ran_and_each_call_carried_one_image(vision_run):
    rows = vision_run.rows
    assert len(rows) == len(PRODUCE) * len(METHODS) * 2
    assert all(r.outcome in ("success", "slip", "crush") for r in vision_run.seen.values()), \
        [r.reason for r in vision_run.seen.values()]
    agents = {}
    for call in vision_run.calls:
        agents.setdefault(rows[call["episode"]].method, []).append(call["agent"])
        assert sum(len(m.get("images", [])) for m in call["messages"]) == 1
        assert len(_image_of(call)) == 4  # sha256, width, height, file: no pixels
        assert set(call["messages"][0]) == {"role", "content"}  # a text message, as it was
    assert sorted(agents["vlm"]) == ["vlm"] * len(PRODUCE)
    assert sorted(agents["paper-vlm"]) == sorted(["adjust", "density", "friction"] * len(PRODUCE))
    # one image per call reached the server; the one that rejects images was sent them too
    assert len(vision_run.server.images) == len(PRODUCE) * (3 + 1)
    assert len(vision_run.blind.requests) >= len(PRODUCE) * len(METHODS)


def test_each_crop_is_its_own_target_at_512_px_and_the_mass_is_read_off_it(vision_run):
    sent = _sent(vision_run.server)
    assert len(sent) == len(PRODUCE)  # one crop per scene, the same for every agent
    vlm_calls = [c for c in vision_run.calls
                 if vision_run.rows[c["episode"]].method == "vlm"]
    assert len(vlm_calls) == len(PRODUCE)
    for call in vlm_calls:
        row = vision_run.rows[call["episode"]]
        image = _image_of(call)
        rgb = sent[image["sha256"]]
        assert max(rgb.shape[:2]) == 512
        assert (image["width"], image["height"]) == (rgb.shape[1], rgb.shape[0])
        r, g, b = _item_colour(rgb)
        if row.produce == "apple":  # red, about as wide as tall
            assert r > 1.8 * g and r > 1.8 * b, (r, g, b)
            assert min(rgb.shape[:2]) > 0.8 * 512
        else:  # a banana: yellow, and its box (so its crop) elongated
            assert g > 0.75 * r and b < 0.6 * g, (r, g, b)
            assert min(rgb.shape[:2]) < 0.8 * 512
        assert row.est_mass_kg == pytest.approx(SeeingServer.mass_of(rgb), rel=1e-3)
        assert dict(call["values"])["spring_constant_n_m"] > 0  # asked under deligrasp
        assert call["prompt_version"] == "vlm-stiffness.v1+image.v1"
    masses = {vision_run.rows[c["episode"]].produce: vision_run.rows[c["episode"]].est_mass_kg
              for c in vlm_calls}
    assert masses["apple"] != pytest.approx(masses["banana"], rel=0.05)


def test_the_log_names_images_by_hash_and_the_run_folder_keeps_each_png_once(vision_run):
    run_dir = vision_run.run_dir
    stored = sorted((run_dir / IMAGES_DIR).iterdir())
    named = {_image_of(c)["sha256"] for c in vision_run.calls}
    assert [p.name for p in stored] == sorted(f"{sha}.png" for sha in named)
    assert len(stored) == len(PRODUCE)  # both models, both methods: one crop per scene
    for path in stored:
        data = path.read_bytes()
        assert hashlib.sha256(data).hexdigest() == path.stem
        assert data in vision_run.server.encoded  # exactly the bytes the server was sent
    for call in vision_run.calls:
        image = _image_of(call)
        assert image["file"] == f"{IMAGES_DIR}/{image['sha256']}.png"
    log = (run_dir / CALLS_FILE).read_text()
    assert "base64" not in log and "iVBORw0KGgo" not in log  # no PNG inline, not even its head
    assert len(log) < 100_000


def test_tokens_and_cost_count_the_image_as_the_provider_reports_it(vision_run):
    for row in vision_run.seen.values():
        assert row.input_tokens == row.llm_calls * (FakeServer.INPUT_TOKENS
                                                          + SeeingServer.IMAGE_TOKENS)
        assert row.output_tokens == row.llm_calls * FakeServer.OUTPUT_TOKENS
        assert row.cost_usd == pytest.approx(
            (row.input_tokens * PRICE_IN + row.output_tokens * PRICE_OUT) / 1e6)


def test_a_server_that_rejects_images_gives_error_rows_that_say_so(vision_run):
    rejected = [r for r in vision_run.rows.values() if r.model == BLIND]
    assert len(rejected) == len(PRODUCE) * len(METHODS)
    for row in rejected:
        assert row.outcome == "error" and "HTTP 400" in row.reason, row.reason
        assert "image input not supported" in row.reason
        assert "does 'Qwen/Qwen2.5-VL-7B-Instruct' at this server take images?" in row.reason
    assert vision_run.code == 1  # errors fail the run unless --allow-errors
    assert f"{len(rejected)} episode(s) ended as error" in vision_run.printed


def test_no_prompt_carries_a_true_number(vision_run):
    assert not scan_run(vision_run.run_dir, vision_run.root / "assets")


def test_run_json_records_the_image_size(vision_run):
    suite = read_run_json(vision_run.run_dir)["suite"]
    assert suite["method_settings"]["image_px"] == 512
    assert suite["methods"] == list(METHODS)


def test_the_recording_shows_the_crop_beside_the_prompts(vision_run):
    rr_chunk = pytest.importorskip("rerun.chunk")
    (key,) = [k for k, r in vision_run.seen.items()
              if r.method == "vlm" and r.produce == "apple"]
    (call,) = [c for c in vision_run.calls if c["episode"] == key]
    sha = _image_of(call)["sha256"]
    (path,) = (vision_run.run_dir / "recordings").glob(f"apple*_{SEES}_vlm_*.rrd")
    chunks = [c for c in rr_chunk.RrdReader(path).stream()
              if c.entity_path == f"/llm/images/{sha[:12]}"]
    assert chunks
    blob = chunks[0].to_record_batch().column("EncodedImage:blob").to_pylist()[0][0]
    assert bytes(blob) == (vision_run.run_dir / IMAGES_DIR / f"{sha}.png").read_bytes()
    text = next(c for c in rr_chunk.RrdReader(path).stream() if c.entity_path == "/text/llm")
    llm = text.to_record_batch().column("TextDocument:text").to_pylist()[0][0]
    assert f"image `{sha[:12]}`" in llm and "The attached image is" in llm


def test_neither_the_key_nor_the_image_payload_is_written_or_printed(vision_run):
    payloads = [base64.b64encode(data).decode()[:64] for data in vision_run.server.encoded]
    scan(vision_run.root, vision_run.printed, [KEY, *payloads])
    sent = vision_run.server.requests[0]["headers"]["Authorization"]
    assert sent == f"Bearer {KEY}"  # the key did go to the server


@pytest.fixture
def workspace(tmp_path, monkeypatch, generated):
    copy_instances(generated, ["apple"], tmp_path / "assets")
    monkeypatch.setenv("DFGRASP_ASSETS_DIR", str(tmp_path / "assets"))
    return tmp_path


def test_a_text_only_model_is_refused_before_the_run(workspace, capsys):
    code = main(["run", "--produce", "apple", "--instances", "1", "--methods", "paper,vlm",
                 "--models", "gpt4o,qwen14b", "--out", str(workspace / "runs"),
                 "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2
    assert "vlm shows the model the camera's image of the item, and qwen14b takes no images" \
        in err
    assert "models that do: gpt4o, qwen-vl-max, qwen2.5-vl-7b, llama3.2-vision" in err
    assert not (workspace / "runs").exists()


def test_an_image_size_out_of_range_is_refused_before_the_run(workspace, capsys):
    suite = workspace / "big.toml"
    suite.write_text('models = ["gpt4o"]\nmethods = ["vlm"]\n\n[method_settings]\n'
                     'image_px = 4096\n')
    code = main(["run", "--suite", str(suite), "--produce", "apple", "--instances", "1",
                 "--out", str(workspace / "runs"), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "[method_settings] image_px = 4096" in err and "2048" in err
    assert not (workspace / "runs").exists()
