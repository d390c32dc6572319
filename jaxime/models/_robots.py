"""Where the URDFs of the optional ``example-robot-data`` package lie.

``example-robot-data`` 6.0.0 ships its robots as data files (under
``site-packages/cmeel.prefix/share/example-robot-data/robots/``) and no Python
module, so they are found through the distribution's file list.
"""

import functools
import importlib.metadata
import os
import pathlib

#: The extra that brings ``example-robot-data`` (and ``pin``, pinocchio, for cross-checks).
EXTRA = "robots"
_DIST = "example-robot-data"

#: Short names for the arms the issue's comparisons use, as paths under ``robots/``.
ALIASES = {
    "panda": "panda_description/urdf/panda.urdf",
    "ur3": "ur_description/urdf/ur3_robot.urdf",
    "ur5": "ur_description/urdf/ur5_robot.urdf",
    "ur10": "ur_description/urdf/ur10_robot.urdf",
    "kinova": "kinova_description/robots/kinova.urdf",
    "xarm7": "xarm_description/urdf/xarm7.urdf",
    "z1": "z1_description/urdf/z1.urdf",
}


@functools.cache
def _urdfs():
    """``{path under robots/: absolute path}`` for every URDF the package ships."""
    try:
        dist = importlib.metadata.distribution(_DIST)
    except importlib.metadata.PackageNotFoundError:
        raise ImportError(
            f"example_robot: the package {_DIST!r} is not installed; install jaxime's optional extra "
            f"with `pip install 'jaxime[{EXTRA}]'` (or `pip install {_DIST}==6.0.0`)"
        ) from None
    out = {}
    for entry in dist.files or ():
        parts = pathlib.PurePosixPath(str(entry)).parts
        if parts[-1].endswith(".urdf") and "robots" in parts:
            rel = "/".join(parts[parts.index("robots") + 1 :])
            out[rel] = pathlib.Path(os.fspath(dist.locate_file(entry))).resolve()
    return out


def example_robot(name):
    """The path of a URDF shipped by ``example-robot-data`` (jaxime's ``robots`` extra).

    Args:
      name: a short name (``"panda"``, ``"ur5"``, ``"kinova"``, ``"ur3"``,
        ``"ur10"``, ``"xarm7"``, ``"z1"``), a file's stem (``"ur5_robot"``,
        ``"talos_left_arm"``; when unique), or its path under ``robots/``
        (``"panda_description/urdf/panda.urdf"``).

    Returns:
      A ``pathlib.Path`` to the ``.urdf`` file (its meshes lie beside it, under
      the same ``*_description`` folder).

    Raises:
      ImportError: ``example-robot-data`` is not installed (the message says
        which extra to install).
      ValueError: no URDF of that name (the message lists the short names and
        the stems).

    Example:
      >>> path = jaxime.models.example_robot("panda")  # needs example-robot-data, jaxime[robots]  # doctest: +SKIP
      >>> arm = jaxime.models.ChainArm.from_urdf(path, link="panda_hand_tcp")  # doctest: +SKIP
    """
    urdfs = _urdfs()
    key = str(name)
    if key in ALIASES and ALIASES[key] in urdfs:
        return urdfs[ALIASES[key]]
    if key in urdfs:
        return urdfs[key]
    stems = {}
    for rel, path in urdfs.items():
        stems.setdefault(pathlib.PurePosixPath(rel).stem, []).append(path)
    if len(stems.get(key, ())) == 1:
        return stems[key][0]
    if key in stems:
        matches = sorted(rel for rel in urdfs if pathlib.PurePosixPath(rel).stem == key)
        raise ValueError(f"example_robot: {key!r} names several URDFs; give one of {', '.join(matches)}")
    raise ValueError(
        f"example_robot: no URDF named {key!r} in {_DIST}; short names: {', '.join(sorted(ALIASES))}; "
        f"file stems: {', '.join(sorted(stems))}"
    )
