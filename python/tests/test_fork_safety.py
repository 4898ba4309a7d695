"""rayon in forked children: torch DataLoader workers call a parallel native function after
the parent already used the rayon pool, and finish (no deadlock)."""

import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent(
    """
    import multiprocessing as mp
    import numpy as np
    import torch
    from torch.utils.data import DataLoader, Dataset
    from arcade import _native

    rng = np.random.default_rng(0)
    ACC = [rng.normal(size=(40, 8)) for _ in range(5)]
    CAND = [rng.normal(size=(40, 8)) for _ in range(32)]

    class Validating(Dataset):
        def __len__(self):
            return 8

        def __getitem__(self, i):
            out = _native.dtw_validate(ACC, CAND, 1.0, seed=i)
            return torch.tensor(float(out["delta"].sum()), dtype=torch.float64)

    parent = _native.dtw_validate(ACC, CAND, 1.0, seed=0)  # starts the pool in the parent
    loader = DataLoader(
        Validating(), batch_size=2, num_workers=2,
        multiprocessing_context=mp.get_context("fork"),
    )
    values = torch.cat(list(loader))
    assert len(values) == 8
    assert abs(float(values[0]) - float(parent["delta"].sum())) < 1e-9 * max(1, abs(float(values[0])))
    print("ok")
    """
)


@pytest.mark.skipif(sys.platform == "win32", reason="no fork on Windows")
def test_dataloader_workers_use_rayon_after_the_parent_did():
    pytest.importorskip("torch")
    r = subprocess.run(
        [sys.executable, "-c", SCRIPT], check=False, capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().endswith("ok")


def test_plain_fork_child_uses_rayon_after_the_parent_did():
    script = textwrap.dedent(
        """
        import os, sys, time
        import numpy as np
        from arcade import _native
        rng = np.random.default_rng(1)
        acc = [rng.normal(size=(30, 4)) for _ in range(4)]
        cand = [rng.normal(size=(30, 4)) for _ in range(40)]
        _native.dtw_validate(acc, cand, 1.0, 0)
        pid = os.fork()
        if pid == 0:
            _native.dtw_validate(acc, cand, 1.0, 0)
            os._exit(0)
        deadline = time.time() + 30
        while time.time() < deadline:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                sys.exit(os.waitstatus_to_exitcode(status))
            time.sleep(0.05)
        os.kill(pid, 9)
        sys.exit("the forked child hung in rayon")
        """
    )
    r = subprocess.run(
        [sys.executable, "-c", script], check=False, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 0, r.stderr
