"""Every example runs as it is, from a fresh folder."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.py"))
# Examples that train neural networks say so in their docstring and need torch (an optional
# extra that CI does not install): CI compiles them; the rest run in full.
NEEDS_EXTRA = "Needs the optional extra:"
CHEAP = [p for p in EXAMPLES if NEEDS_EXTRA not in p.read_text()]


@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_compiles(script):
    compile(script.read_text(), str(script), "exec")


@pytest.mark.slow
@pytest.mark.parametrize("script", CHEAP, ids=lambda p: p.name)
def test_example_runs(script, tmp_path):
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip()
    # Outputs go under results/examples/, nothing else into the working folder.
    assert {p.name for p in tmp_path.iterdir()} <= {"results"}


def test_there_are_examples():
    assert len(CHEAP) >= 6 and len(EXAMPLES) - len(CHEAP) == 4
