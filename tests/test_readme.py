"""The README's library example runs as written, and the README stays a front door."""

import re
import subprocess
import sys
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"
#: the README is the front door; reference material lives in docs/
MAX_README_LINES = 200


def _section(text, heading):
    start = text.index(f"## {heading}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else None]


def test_the_library_example_runs_as_written(tmp_path):
    block = re.search(r"```python\n(.*?)```", _section(README.read_text(), "Library example"), re.S).group(1)
    assert len(block.strip().splitlines()) <= 10
    script = tmp_path / "example.py"
    script.write_text(block)
    p = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    first, second = p.stdout.strip().splitlines()
    assert first.startswith("angle of attack 0.06") and first.endswith("stable: True"), first
    rms, predicted = (float(v) for v in re.findall(r"([0-9.]+) N m", second))
    assert 0.6 < rms / predicted < 1.4  # ten minutes of turbulence: a sampling error of about 10 %


def test_the_readme_is_a_front_door():
    text = README.read_text()
    assert len(text.splitlines()) <= MAX_README_LINES
    assert "make demo" in text and "make test" in text
