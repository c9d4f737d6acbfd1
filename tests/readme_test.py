"""The README's API example runs and prints what its comment says."""

import contextlib
import io
import re
from pathlib import Path

import control
import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def _api_block() -> str:
    text = README.read_text()
    section = text[text.index("## The public API"):]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_example_runs_and_prints_the_commented_output():
    block = _api_block()
    expected = re.search(r"print\(.*\)\s+# (.*)", block).group(1).strip()
    out = io.StringIO()
    env: dict = {}
    with contextlib.redirect_stdout(out):
        exec(compile(block, "README.md", "exec"), env)
    assert out.getvalue().strip() == expected
    # What the other comments of the example say.
    assert isinstance(env["data"], control.TimeResponseData)
    assert np.array_equal(env["data"].outputs[0], env["resp"].y)
    assert isinstance(env["L"], control.FrequencyResponseData)
    assert abs(env["pm"] - env["ev"].stability.phase_margin_deg) < 1e-3
    assert isinstance(env["G"], control.TransferFunction)


def test_readme_old_form_gives_the_same_floats():
    from fosp_utils import Design, Plant, evaluate

    plant = Plant(K=1.0, T=20.0, n=4.0)
    old = evaluate(1.5, 0.08, 1.2, 0.8, plant=plant, model=None, method="exact")
    new = evaluate(Design(1.5, 0.08, 1.2, 0.8), plant=plant, model=None, method="exact")
    assert (old.itae, old.energy, old.stable) == (new.itae, new.energy, new.stable)
    assert tuple(old.error) == tuple(new.error)
