"""ARCADE: scalable demonstration collection and generation for imitation learning.

One demonstration of a robot-arm task becomes hundreds of validated
demonstrations (key poses, IK, RRT-Connect, DTW validation), and a Behavioral
Cloning policy is trained on them. The heavy lifting is in Rust
(``arcade._native``); this package is the Python API.

- :func:`load_dataset` / :func:`write_dataset`: dataset files (MCAP) as NumPy arrays;
- :mod:`arcade.policy` (``GaussianMLP``), :mod:`arcade.train` (``arcade-train``): the BC
  policy and its trainer (``pip install 'arcade[train]'``);
- :mod:`arcade.export` (``arcade-export``): robomimic HDF5 and LeRobot v3.0 datasets
  (``pip install 'arcade[export]'``);
- :mod:`arcade.sim`: the tasks in MuJoCo, rollouts, replays, Task Completion Error
  (``pip install 'arcade[sim]'``); :mod:`arcade.study` (``arcade-study``): the paper's study
  (``pip install 'arcade[study]'``).

Native parallel work (rayon) is safe in forked children such as torch DataLoader
workers: the extension module gives each process its own thread pool.
"""

from arcade import _native
from arcade._native import DatasetReader, DatasetWriter, Demonstration
from arcade.dataset import (
    ROLES,
    Dataset,
    Episode,
    detect_key_poses,
    load_dataset,
    make_episode,
    sample_waypoints,
    split_episodes,
    write_dataset,
)
from arcade.errors import (
    ArcadeError,
    DatasetError,
    FileError,
    IkError,
    InputError,
    PlanningError,
    UrdfError,
    ValidationError,
)
from arcade.generation import generate, merge, scale
from arcade.robot import Group, Robot

__version__: str = _native.__version__


def __getattr__(name: str):
    # The torch-based parts load on first use, so that `import arcade` needs only NumPy.
    if name == "TransitionDataset":
        from arcade.dataset import TransitionDataset

        return TransitionDataset
    if name == "GaussianMLP":
        from arcade.policy import GaussianMLP

        return GaussianMLP
    raise AttributeError(f"module 'arcade' has no attribute {name!r}")


__all__ = [
    "ROLES",
    "ArcadeError",
    "Dataset",
    "DatasetError",
    "DatasetReader",
    "DatasetWriter",
    "Demonstration",
    "Episode",
    "FileError",
    "Group",
    "IkError",
    "InputError",
    "PlanningError",
    "Robot",
    "UrdfError",
    "ValidationError",
    "__version__",
    "detect_key_poses",
    "generate",
    "load_dataset",
    "make_episode",
    "merge",
    "sample_waypoints",
    "scale",
    "split_episodes",
    "write_dataset",
]
