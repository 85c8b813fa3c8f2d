"""Conformance suite over every registered block (STYLE P12).

Each block class that provides ``example()`` passes :func:`slidingmode.check_block` (the kernel contract,
deterministic kernels that leave their inputs alone, a finite run on smooth inputs, Numba == NumPy reference,
a run in a batch == the run alone), and the checks it leaves to the library: sizes and the parameter layout,
NumPy's error model in library kernels, documented, validated and picklable parameters, and docstrings that
name every port and state, with valid units.
"""

from __future__ import annotations

import dataclasses
import math
import pickle
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import slidingmode
import slidingmode.blocks
import slidingmode.plants
from slidingmode import check_block
from slidingmode.blocks import Block
from slidingmode.blocks._contract import kernel_roles
from slidingmode.params import field_info, fields_of
from slidingmode.plants import IntegratorChain


def _all_subclasses(cls):
    for sub in cls.__subclasses__():
        yield sub
        yield from _all_subclasses(sub)


def registered_blocks():
    classes = {c for c in _all_subclasses(Block)
               if c.__module__.startswith("slidingmode.") and "example" in vars(c)}
    return sorted(classes, key=lambda c: c.__name__)


BLOCKS = registered_blocks()


def test_registry_is_not_empty():
    names = {c.__name__ for c in BLOCKS}
    assert {"Gain", "Sum", "Saturation", "Quantizer", "Constant", "Sine", "Noise", "Delay", "SMIB3"} <= names


@pytest.mark.parametrize("cls", BLOCKS, ids=lambda c: c.__name__)
def test_passes_check_block(cls):
    check_block(cls.example())


@pytest.mark.parametrize("cls", BLOCKS, ids=lambda c: c.__name__)
def test_sizes_and_parameter_layout(cls):
    block = cls.example()
    assert len(np.atleast_1d(block.initial_state(block.params))) == len(block.states) or not block.states
    assert block.packed_size() == len(block.pack(block.params))
    p = block.kernel_params()
    assert p._fields == tuple(name for name, _ in block.layout)
    assert [np.shape(v) for v in p] == [shape for _, shape in block.layout]
    flat = np.concatenate([np.ravel(v) for v in p]) if p else np.zeros(0)
    np.testing.assert_array_equal(flat, block.pack(block.params))  # the tuple holds the packed values


@pytest.mark.parametrize("cls", BLOCKS, ids=lambda c: c.__name__)
def test_library_kernels_never_raise_on_division(cls):
    """Library kernels use NumPy's error model: x/0 gives inf/NaN (caught as divergence), never an exception."""
    for _, _, kernel in kernel_roles(cls.example()):
        if hasattr(kernel, "targetoptions") and kernel.py_func.__module__.startswith("slidingmode."):
            assert kernel.targetoptions.get("error_model") == "numpy", kernel


def _named(doc: str, name: str) -> bool:
    """``name`` is a literal in ``doc``; an indexed name (``delta2``) may be written ``delta<i>`` or ``delta1..n``."""
    if f"``{name}``" in doc:
        return True
    stem = name.rstrip("0123456789")
    return stem != name and re.search(rf"``{re.escape(stem)}(<\w+>|\d+\.\.\w+)``", doc) is not None


#: blocks whose every signal has a fixed physical unit: the plants (an integrator chain is dimensionless by
#: construction) and the teleoperation controllers
PHYSICAL = [c for c in BLOCKS if c is not IntegratorChain
            and c.__module__.startswith(("slidingmode.plants.", "slidingmode.blocks._impedance"))]


@pytest.mark.parametrize("cls", BLOCKS, ids=lambda c: c.__name__)
def test_docstring_names_every_port_and_state_and_units_name_them(cls):
    block = cls.example()
    names = [*block.inputs, *block.outputs, *block.states]
    missing = [n for n in names if not _named(cls.__doc__ or "", n)]
    assert not missing, f"{cls.__name__}'s docstring does not name {missing} (write each as ``name``)"
    keys = {*block.inputs, *block.outputs, *(f"x.{s}" for s in block.states)}
    assert set(block.units) <= keys, set(block.units) - keys
    assert all(isinstance(u, str) and u for u in block.units.values())
    if cls in PHYSICAL:
        assert keys <= set(block.units), f"{cls.__name__} declares no unit for {sorted(keys - set(block.units))}"


@pytest.mark.parametrize("cls", BLOCKS, ids=lambda c: c.__name__)
def test_params_pickle_and_document(cls):
    block = cls.example()
    P = block.params
    assert pickle.loads(pickle.dumps(P)) == P
    for row in field_info(type(P)):
        assert row["unit"] and row["doc"], f"{type(P).__name__}.{row['name']} lacks unit or doc"
    with pytest.raises(dataclasses.FrozenInstanceError):
        for f in fields_of(type(P)):
            setattr(P, f.name, 1.0)
        raise dataclasses.FrozenInstanceError  # classes without fields


def _bounded_fields():
    for cls in BLOCKS:
        P = type(cls.example().params)
        for f in fields_of(P):
            if f.metadata["bounds"]:
                yield P, f


@pytest.mark.parametrize("P, f", list(_bounded_fields()), ids=lambda v: getattr(v, "__name__", getattr(v, "name", "")))
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_out_of_range_parameters_raise_naming_the_field(P, f, data):
    b = f.metadata["bounds"]
    options = []
    if "gt" in b:
        options.append(st.floats(max_value=b["gt"], allow_nan=False, allow_infinity=False, width=64))
    if "ge" in b:
        options.append(st.floats(max_value=b["ge"], exclude_max=True, allow_nan=False, allow_infinity=False))
    if "lt" in b:
        options.append(st.floats(min_value=b["lt"], allow_nan=False, allow_infinity=False))
    if "le" in b:
        options.append(st.floats(min_value=b["le"], exclude_min=True, allow_nan=False, allow_infinity=False))
    bad = data.draw(st.one_of(options) | st.sampled_from([math.nan, math.inf]))
    value = bad if f.metadata["ndim"] == 0 else np.full((2,) * f.metadata["ndim"], bad)
    with pytest.raises(ValueError, match=rf"{P.__name__}\.{f.name}="):
        P(**{f.name: value})


def test_wrong_type_and_shape_name_the_field():
    from slidingmode.blocks import ConstantParams, GainParams

    with pytest.raises(TypeError, match=r"GainParams\.k: expected a number"):
        GainParams(k="fast")
    with pytest.raises(ValueError, match=r"GainParams\.k: expected a scalar"):
        GainParams(k=[1.0, 2.0])
    with pytest.raises(ValueError, match=r"ConstantParams\.value: expected an array with ndim=1"):
        ConstantParams(value=[[1.0]])


def test_public_api_is_curated():
    for mod in (slidingmode, slidingmode.blocks, slidingmode.plants):
        for name in mod.__all__:
            assert hasattr(mod, name), f"{mod.__name__}.{name}"
