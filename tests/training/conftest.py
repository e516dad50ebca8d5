import pytest

from drive.data.synthetic import generate_dataset
from drive.data.synthetic.pipeline import load_preset


@pytest.fixture(scope="session")
def tiny_root(tmp_path_factory):
    """The `tiny` synthetic preset in the dada_small layout, generated once and only read by the tests."""
    out = tmp_path_factory.mktemp("tiny")
    generate_dataset(load_preset("tiny", formats=["dada_small"]), out)
    return out / "dada_small"
