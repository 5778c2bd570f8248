"""The model registry: names, aliases, keys and base URLs from the environment, readiness."""

from __future__ import annotations

import pytest

from dfgrasp.errors import ConfigError, CredentialsError, UnknownNameError
from dfgrasp.reasoning.models import check_ready, get_client, list_models
from dfgrasp.reasoning.models import registry
from dfgrasp.reasoning.models.registry import env_prefix, models, resolve, vision_models

PAPER_MODELS = [
    "gpt4o",
    "qwen14b",
    "qwen-max",
    "qwen-plus",
    "deepseek-v3",
    "deepseek-r1",
    "claude-3.5-sonnet",
]
# the vision models beyond the paper's: DashScope's, and two served locally (vLLM, Ollama)
VISION_MODELS = ["qwen-vl-max", "qwen2.5-vl-7b", "llama3.2-vision"]


def test_registered_names():
    assert set(PAPER_MODELS) | set(VISION_MODELS) | {"openai-compatible", "table", "naive"} == \
        set(models().names())


def test_which_models_take_images_and_where_they_are_served():
    assert vision_models() == ["gpt4o", "qwen-vl-max", "qwen2.5-vl-7b", "llama3.2-vision",
                               "claude-3.5-sonnet", "openai-compatible:<model-id>"]
    assert not any(models().get(n).vision for n in ("qwen14b", "qwen-max", "deepseek-v3",
                                                   "table", "naive"))
    endpoints = {n: (models().get(n).base_url, models().get(n).model_id) for n in VISION_MODELS}
    assert endpoints == {
        "qwen-vl-max": ("https://dashscope.aliyuncs.com/compatible-mode/v1", "qwen-vl-max"),
        "qwen2.5-vl-7b": ("http://127.0.0.1:8000/v1", "Qwen/Qwen2.5-VL-7B-Instruct"),  # vLLM
        "llama3.2-vision": ("http://127.0.0.1:11434/v1", "llama3.2-vision"),  # Ollama
    }
    rows = {row.name: row for row in list_models()}
    assert rows["qwen2.5-vl-7b"].vision and not rows["qwen14b"].vision


def test_an_offline_model_marked_vision_is_refused(monkeypatch):
    text = "[table]\nprovider = \"table\"\nmodel_id = \"t\"\nkey_required = false\nvision = true\n"
    monkeypatch.setattr(registry, "resources", _Files(text))
    models.cache_clear()
    try:
        with pytest.raises(ConfigError, match=r"models.toml \[table\]: the offline table model "
                                              r"reads text only"):
            models()
    finally:
        monkeypatch.undo()
        models.cache_clear()


class _Files:
    """``importlib.resources`` as far as ``models()`` reads it, serving ``text``."""

    def __init__(self, text: str) -> None:
        self.text = text

    def files(self, package: str):
        return self

    def joinpath(self, path: str):
        return self

    def read_text(self) -> str:
        return self.text


@pytest.mark.parametrize(
    ("alias", "canonical"),
    [("gpt-4o", "gpt4o"), ("deepseek-chat", "deepseek-v3"), ("deepseek-reasoner", "deepseek-r1")],
)
def test_aliases(alias, canonical, monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "k")
    monkeypatch.setenv("DEEPSEEK_API_KEY", "k")
    assert resolve(alias).name == canonical


DASHSCOPE = "https://dashscope.aliyuncs.com/compatible-mode/v1"
DEEPSEEK = "https://api.deepseek.com"


@pytest.mark.parametrize(
    ("name", "model_id", "base_url", "key_env"),
    [
        ("gpt4o", "gpt-4o", "https://api.openai.com/v1", "OPENAI_API_KEY"),
        ("qwen-max", "qwen-max", DASHSCOPE, "DASHSCOPE_API_KEY"),
        ("qwen-plus", "qwen-plus", DASHSCOPE, "DASHSCOPE_API_KEY"),
        ("deepseek-v3", "deepseek-chat", DEEPSEEK, "DEEPSEEK_API_KEY"),
        ("deepseek-r1", "deepseek-reasoner", DEEPSEEK, "DEEPSEEK_API_KEY"),
        ("claude-3.5-sonnet", "claude-3-5-sonnet-20241022", "https://api.anthropic.com/v1",
         "ANTHROPIC_API_KEY"),
    ],
)  # fmt: skip
def test_hosted_models_use_the_providers_usual_key(name, model_id, base_url, key_env, monkeypatch):
    monkeypatch.setenv(key_env, "sk-provider")
    endpoint = resolve(name)
    assert (endpoint.spec.model_id, endpoint.base_url) == (model_id, base_url)
    assert (endpoint.api_key, endpoint.key_source) == ("sk-provider", key_env)


def test_missing_key_names_the_variables():
    with pytest.raises(CredentialsError, match="set DFGRASP_GPT4O_API_KEY or OPENAI_API_KEY"):
        resolve("gpt4o")


def test_get_client_fails_before_any_request():
    with pytest.raises(CredentialsError, match="DFGRASP_CLAUDE_3_5_SONNET_API_KEY"):
        get_client("claude-3.5-sonnet")


def test_dfgrasp_variables_take_precedence(monkeypatch):
    monkeypatch.setenv("DASHSCOPE_API_KEY", "sk-provider")
    monkeypatch.setenv("DFGRASP_QWEN_MAX_API_KEY", "sk-dfgrasp")
    monkeypatch.setenv(
        "DFGRASP_QWEN_MAX_BASE_URL", "https://dashscope-intl.aliyuncs.com/compatible-mode/v1"
    )
    endpoint = resolve("qwen-max")
    assert (endpoint.api_key, endpoint.key_source) == ("sk-dfgrasp", "DFGRASP_QWEN_MAX_API_KEY")
    assert endpoint.base_url.startswith("https://dashscope-intl")


def test_empty_variable_counts_as_unset(monkeypatch):
    monkeypatch.setenv("DFGRASP_GPT4O_API_KEY", "  ")
    with pytest.raises(CredentialsError):
        resolve("gpt4o")


def test_key_never_in_repr(monkeypatch):
    monkeypatch.setenv("OPENAI_API_KEY", "sk-secret")
    assert "sk-secret" not in repr(resolve("gpt4o"))


def test_local_server_needs_no_key():
    endpoint = resolve("qwen14b")
    assert endpoint.base_url == "http://127.0.0.1:8000/v1"
    assert endpoint.api_key is None


def test_local_server_sends_a_key_when_set(monkeypatch):
    monkeypatch.setenv("DFGRASP_QWEN14B_API_KEY", "vllm-token")
    assert resolve("qwen14b").api_key == "vllm-token"


def test_generic_openai_compatible(monkeypatch):
    with pytest.raises(CredentialsError, match="DFGRASP_OPENAI_COMPATIBLE_BASE_URL"):
        resolve("openai-compatible:qwen2.5:14b")
    monkeypatch.setenv("DFGRASP_OPENAI_COMPATIBLE_BASE_URL", "http://127.0.0.1:11434/v1")
    endpoint = resolve("openai-compatible:qwen2.5:14b")
    assert endpoint.name == "openai-compatible:qwen2.5:14b"
    assert endpoint.spec.model_id == "qwen2.5:14b"
    assert endpoint.api_key is None


@pytest.mark.parametrize("name", ["openai-compatible", "openai-compatible:", "openai-compatible: "])
def test_generic_needs_a_model_id(name):
    with pytest.raises(ConfigError, match="needs a model id"):
        resolve(name)


def test_base_url_must_be_http(monkeypatch):
    monkeypatch.setenv("DFGRASP_QWEN14B_BASE_URL", "127.0.0.1:8000/v1")
    with pytest.raises(ConfigError, match="http:// or https://"):
        resolve("qwen14b")


def test_unknown_model_lists_the_known():
    with pytest.raises(UnknownNameError) as err:
        resolve("gpt5")
    message = str(err.value)
    for name in [*PAPER_MODELS, "openai-compatible:<model-id>", "table", "naive"]:
        assert name in message


def test_check_ready_names_every_missing_variable(monkeypatch):
    monkeypatch.setenv("DEEPSEEK_API_KEY", "k")
    check_ready(["table", "naive", "qwen14b", "deepseek-v3", "deepseek-r1"])
    with pytest.raises(CredentialsError) as err:
        check_ready(["gpt4o", "table", "qwen-plus"])
    assert "OPENAI_API_KEY" in str(err.value) and "DASHSCOPE_API_KEY" in str(err.value)
    with pytest.raises(UnknownNameError):
        check_ready(["gpt5"])


def test_list_models(monkeypatch):
    monkeypatch.setenv("ANTHROPIC_API_KEY", "k")
    rows = {row.name: row for row in list_models()}
    assert set(rows) == {*PAPER_MODELS, *VISION_MODELS, "openai-compatible:<model-id>", "table",
                         "naive"}
    assert rows["table"].ready and rows["naive"].ready and rows["qwen14b"].ready
    assert rows["claude-3.5-sonnet"].ready
    assert "ANTHROPIC_API_KEY" in rows["claude-3.5-sonnet"].reason
    assert not rows["gpt4o"].ready and "OPENAI_API_KEY" in rows["gpt4o"].reason
    assert not rows["openai-compatible:<model-id>"].ready
    assert "k" not in rows["claude-3.5-sonnet"].reason.split()


@pytest.mark.parametrize(
    ("name", "prefix"),
    [
        ("gpt4o", "DFGRASP_GPT4O"),
        ("claude-3.5-sonnet", "DFGRASP_CLAUDE_3_5_SONNET"),
        ("deepseek-r1", "DFGRASP_DEEPSEEK_R1"),
        ("openai-compatible", "DFGRASP_OPENAI_COMPATIBLE"),
    ],
)
def test_env_prefix(name, prefix):
    assert env_prefix(name) == prefix


def test_prices_are_set_for_hosted_models():
    for name in PAPER_MODELS + VISION_MODELS:
        spec = models().get(name)
        hosted = spec.base_url.startswith("https://")
        assert (spec.price_input_usd_per_mtok > 0) == hosted, name
        assert (spec.price_output_usd_per_mtok > 0) == hosted, name
