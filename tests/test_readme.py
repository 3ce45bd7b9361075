"""The README is the front door: its Python runs and its commands match CI."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def test_quickstart_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # what the snippets write lands here
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert blocks
    for code in blocks:
        exec(compile(code, "README.md", "exec"), {})


def test_ci_runs_the_readme_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    command = "python -m pytest -q"
    assert f"&& {command}\n" in README and f"\n{command}\n" in ci


def test_the_readme_lists_each_channel_model_with_the_parameters_its_class_declares():
    import dataclasses

    import comms

    rows = dict(re.findall(r"^\| ((?:`[a-z_0-9]+`(?:, )?)+) \| (.*) \|$", README, re.M))
    for name, cls in comms.channels.CHANNELS.items():
        if not cls.__module__.startswith("comms.channels"):
            continue  # (a model the tests register)
        row = next(v for k, v in rows.items() if f"`{name}`" in k)
        declared = [(f.name, f.default) for f in dataclasses.fields(cls) if f.name != "range_m"]
        assert re.findall(r"`([a-z_0-9]+)` (-?[0-9.]+)", row) == [(n, f"{d:g}") for n, d in declared], name
