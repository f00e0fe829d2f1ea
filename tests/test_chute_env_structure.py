"""The structure of chute_env: ``import chute_env`` loads neither scipy.signal (the turbulence
filter) nor the rendering (Pillow, matplotlib) until they are used."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAZY = ("scipy.signal", "chute_env.rendering", "matplotlib", "PIL")


def _run(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.splitlines()[-1])


def _loaded() -> str:
    return f"sorted({{m.split('.')[0] if m.startswith(('matplotlib', 'PIL')) else m for m in " \
           f"sys.modules if m in {LAZY!r} or m.startswith(('matplotlib.', 'PIL.'))}})"


def test_import_loads_neither_the_filter_nor_the_rendering(tmp_path):
    gif = tmp_path / "one.gif"
    result = _run(f"""
import json, sys
import numpy as np
import gymnasium as gym
import chute_env
from chute_env.wind import Dryden
out = {{"import": {_loaded()}}}
env = gym.make("MarsParachute-v0", randomization="nominal")
env.reset(seed=0)
env.step(np.zeros(1, np.float32))
out["episode"] = {_loaded()}
field = Dryden(intensity_m_s=2.0, length_m=50.0).sample(np.random.default_rng(1), 5, 1.0)
out["filter"] = {_loaded()}
out["field"] = field.tolist()
frame = gym.make("MarsParachute-v0", render_mode="rgb_array")
frame.reset(seed=0)
chute_env.save_gif([frame.render()] * 2, {str(gif)!r}, fps=5)
out["render"] = {_loaded()}
print(json.dumps(out))
""")
    assert result["import"] == []
    assert result["episode"] == []  # no Dryden field, no render
    assert result["filter"] == ["scipy.signal"]
    assert result["render"] == ["PIL", "chute_env.rendering", "scipy.signal"]
    assert gif.stat().st_size > 0
    # the filter is the AR(1) recursion of the stationary field
    import numpy as np

    from chute_env.wind import Dryden

    d = Dryden(intensity_m_s=2.0, length_m=50.0)
    phi = np.exp(-1.0 / 50.0)
    noise = np.random.default_rng(1).standard_normal(5) * 2.0 * np.sqrt(1.0 - phi * phi)
    noise[0] /= np.sqrt(1.0 - phi * phi)
    expected = [noise[0]]
    for x in noise[1:]:
        expected.append(x + phi * expected[-1])
    np.testing.assert_allclose(result["field"], expected, rtol=1e-12)
    np.testing.assert_array_equal(d.sample(np.random.default_rng(1), 5, 1.0), result["field"])
