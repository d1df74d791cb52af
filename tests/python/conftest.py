"""Shared fixtures of the Python tests: the reference states and model dicts."""

import json
from pathlib import Path

import pytest

import fbknee

DATA = Path(__file__).resolve().parent.parent / "data"


@pytest.fixture(scope="session")
def reference():
    """tests/data/reference_states.json: an independent implementation of SPEC.md."""
    with open(DATA / "reference_states.json") as f:
        return json.load(f)


@pytest.fixture
def model_dict():
    """The built-in crossed model as a fresh dict, to edit."""
    return fbknee.Model.default().to_dict()


def with_knee(model, **changes):
    """A copy of the model dict `model` with the knee's fields changed."""
    return {**model, "knee": {**model["knee"], **changes}}
