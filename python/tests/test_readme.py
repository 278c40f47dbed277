"""The README's Python block (after `pip install ./python`) runs as written, against the
installed package, from a folder that is not the checkout."""

from __future__ import annotations

import re
import subprocess
import sys

from conftest import REPO


def readme_block() -> str:
    text = (REPO / "README.md").read_text()
    m = re.search(r"```\npip install \./python\n```\n```python\n(.*?)```", text, re.S)
    assert m, "README.md: no ```python block after `pip install ./python`"
    return m.group(1)


def test_the_readme_agent_loop_runs(tmp_path):
    code = readme_block()
    assert len(code.strip().splitlines()) <= 5, "the README promises a five-line loop"
    # Run as written, then report what it left behind.
    check = code + "\nprint(len(obs['context']), int(infos['step'].max()))\n"
    p = subprocess.run([sys.executable, "-c", check], cwd=tmp_path, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    n, max_step = p.stdout.split()
    assert int(n) == 8 and int(max_step) >= 1, p.stdout
