"""What the study tests share: a one-worker LocalCluster per module, and small study files."""

import pytest

from ..sweep.conftest import study_text


@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of one worker process on loopback for the sweeps of one test module."""
    from grainshear.sweep import local_cluster

    c = local_cluster(1)
    yield c
    c.close()


def study_file(tmp_path, name, **kw) -> str:
    """Write a small 2D shear study (keywords of :func:`study_text`) as ``tmp_path/name.toml``; its path."""
    path = tmp_path / f"{name}.toml"
    path.write_text(study_text(**kw))
    return str(path)
