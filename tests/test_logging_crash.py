"""A run killed part-way (SIGKILL, no clean close) leaves an MCAP file that reads back up to its last round."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from harness.logging import read_mcap, read_run

TESTS = Path(__file__).parent

# Solves the test scene with an MCAP logger and an observer that kills the process after round 1, so the file
# never gets its summary or footer.
SCRIPT = textwrap.dedent(
    """
    import os, signal, sys
    sys.path.insert(0, sys.argv[2])
    from logging_scene import OPTIONS, plate_scene
    from harness.logging import observers_for
    from harness.run import solve_scene

    class KillAfterTwoRounds:
        def start(self, info): pass
        def round(self, event):
            if event.round == 1:
                os.kill(os.getpid(), signal.SIGKILL)
        def finish(self, result): pass

    scene = plate_scene()
    observers = [*observers_for(mcap=sys.argv[1], scene=scene, case="killed"), KillAfterTwoRounds()]
    solve_scene(scene, OPTIONS, case="killed", observers=observers)
    """
)


def test_killed_run_reads_up_to_its_last_round(tmp_path):
    path = tmp_path / "killed.mcap"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(path), str(TESTS)], env=env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr

    # The kill was real: the file has no footer, so a seeking reader cannot find its summary.
    assert path.read_bytes()[-8:] != b"\x89MCAP0\r\n"
    with path.open("rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except Exception:
            summary = None
    assert summary is None

    run = read_run(path)
    assert run.truncated and run.result is None and run.status == "incomplete"
    df = read_mcap(path)
    assert list(df["round"]) == [0, 1]
    assert set(df["status"]) == {"incomplete"} and set(df["case"]) == {"killed"}
    joints = df.columns[df.columns.get_loc("solver_message") + 1 :]
    assert len(joints) == len(json.loads(run.run["joint_names"])) and np.all(np.isfinite(df[joints].to_numpy()))
    assert df["new_pairs"].iloc[1] > 0 and "scene.xml" in run.attachments


def test_killed_run_leaves_a_rerun_recording_with_its_rounds(tmp_path):
    path = tmp_path / "killed.rrd"
    script = SCRIPT.replace("observers_for(mcap=sys.argv[1]", "observers_for(rrd=sys.argv[1]")
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.run(
        [sys.executable, "-c", script, str(path), str(TESTS)], env=env, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == -signal.SIGKILL, proc.stderr
    rerun_cli = Path(sys.executable).parent / "rerun"
    printed = subprocess.run([str(rerun_cli), "rrd", "print", str(path)], capture_output=True, text=True, timeout=60)
    chunks = [line for line in printed.stdout.splitlines() if line.startswith("Chunk(")]
    # Both rounds that finished before the kill are in the file: the per-round scalars and the body spheres.
    assert sum(" - /solver/objective " in c for c in chunks) == 2
    assert sum(" - /world/body/spheres " in c for c in chunks) == 2
    assert any(" - /world/obstacles/" in c for c in chunks)
