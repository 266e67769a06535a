"""The README's commands are the real ones."""

import re

from conftest import ROOT


def _test_command_in_ci():
    text = (ROOT / ".ci" / "run").read_text()
    return re.search(r"^TEST_COMMAND='(.*)'$", text, re.MULTILINE).group(1)


def test_readme_test_command_is_what_ci_runs():
    blocks = re.findall(r"```bash\n(.*?)\n```", (ROOT / "README.md").read_text(), re.DOTALL)
    assert len(blocks) >= 2
    assert blocks[1].strip() == _test_command_in_ci()
    assert "srl-jax paper" in blocks[0]
