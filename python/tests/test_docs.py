"""The example of docs/python.md runs as written."""
import os
import re
import subprocess
import sys

DOC = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "docs", "python.md")


def test_the_minari_to_gymnasium_example_runs(tmp_path):
    text = open(DOC, encoding="utf-8").read()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    script = tmp_path / "example.py"
    script.write_text(code)
    # Minari's datasets in the test's directory, not the user's.
    env = dict(os.environ, MINARI_DATASETS_PATH=str(tmp_path / "minari"))
    done = subprocess.run([sys.executable, "-W", "ignore", str(script)], cwd=tmp_path,
                          env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    rate = int(re.search(r"success on 100 new episodes: (\d+)%", done.stdout).group(1))
    # 91% when measured (4,000 training steps); 80 leaves room for another machine's
    # floating-point reductions and still fails a pipeline that learned nothing.
    assert rate >= 80, done.stdout
