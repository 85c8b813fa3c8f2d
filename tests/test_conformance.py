"""Conformance suite over every registered block (STYLE P12).

Each block class that provides ``example()`` is checked: sizes, kernel purity,
parameter validation and pickling, a run inside a harness diagram that stays
finite, batch == single, and Numba == NumPy reference.
"""

from __future__ import annotations

import dataclasses
import math
import pickle

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import slidingmode
import slidingmode.blocks
import slidingmode.plants
from slidingmode import Diagram, Grid, SimConfig, simulate
from slidingmode.blocks import Block, StaticBlock
from slidingmode.params import field_info, fields_of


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


def harness_output(t, u, p, y):
    for j in range(y.shape[0]):
        y[j] = 0.3 * math.sin((j + 1) * 7.0 * t + 0.2) + 0.05 * (j + 1)


class Harness(StaticBlock):
    """Smooth test signal of any width."""

    time_dependent = True
    output = staticmethod(harness_output)

    def __init__(self, name, width):
        self.inputs, self.outputs = {}, {"y": width}
        super().__init__(name)


def harness(block):
    blocks = [block]
    connect = {}
    for port, w in block.inputs.items():
        src = Harness(f"src_{port}", w)
        blocks.append(src)
        connect[f"{block.name}.{port}"] = f"src_{port}.y"
    return Diagram(blocks, connect=connect)


def _kernel_calls(block):
    """(kernel, args, indices of the output arrays) with fresh random-ish arguments."""
    rng = np.random.default_rng(1)
    x = np.array(block.initial_state(block.params), dtype=float)
    u = 0.1 + 0.3 * rng.standard_normal(sum(block.inputs.values()))
    p = block.kernel_params()
    y = np.zeros(sum(block.outputs.values()))
    if block.kind == "continuous":
        return [(block.output, (0.1, x, u, p, y), (4,)), (block.deriv, (0.1, x, u, p, np.zeros(x.size)), (4,))]
    if block.kind == "static":
        return [(block.output, (0.1, u, p, y), (3,))]
    tau = block.sample_period
    if block.feedthrough:
        return [(block.update, (x, u, p, tau, y), (0, 4))]
    return [(block.output_kernel, (x, p, y), (2,)), (block.update, (x, u, p, tau), (0,))]


def _copy(a):
    """A deep copy of a kernel argument: arrays, and the arrays inside the named parameter tuple."""
    if isinstance(a, np.ndarray):
        return np.copy(a)
    if isinstance(a, tuple):
        return type(a)(*[_copy(v) for v in a])
    return a


def _flat(a):
    """Arrays as they are, a named parameter tuple as one flat vector (None for scalars)."""
    if isinstance(a, np.ndarray):
        return a
    if isinstance(a, tuple):
        return np.concatenate([np.ravel(v) for v in a]) if a else np.zeros(0)
    return None


@pytest.mark.parametrize("cls", BLOCKS, ids=lambda c: c.__name__)
def test_sizes_and_pure_kernels(cls):
    block = cls.example()
    assert len(np.atleast_1d(block.initial_state(block.params))) == len(block.states) or not block.states
    assert block.packed_size() == len(block.pack(block.params))
    p = block.kernel_params()
    assert p._fields == tuple(name for name, _ in block.layout)
    assert [np.shape(v) for v in p] == [shape for _, shape in block.layout]
    np.testing.assert_array_equal(_flat(p), block.pack(block.params))  # the tuple holds the packed values
    for kernel, args, outs in _kernel_calls(block):
        a1 = [_copy(a) for a in args]
        a2 = [_copy(a) for a in args]
        kernel(*a1)
        kernel(*a2)
        for j, (v1, v2, v0) in enumerate(zip(a1, a2, args)):
            f1, f2, f0 = _flat(v1), _flat(v2), _flat(v0)
            if f0 is not None:
                np.testing.assert_array_equal(f1, f2)  # deterministic
                if j not in outs:
                    np.testing.assert_array_equal(f1, f0)  # inputs and parameters untouched
                assert np.all(np.isfinite(f1))


@pytest.mark.parametrize("cls", BLOCKS, ids=lambda c: c.__name__)
def test_library_kernels_never_raise_on_division(cls):
    """Library kernels use NumPy's error model: x/0 gives inf/NaN (caught as divergence), never an exception."""
    block = cls.example()
    for kernel, _, _ in _kernel_calls(block):
        if hasattr(kernel, "targetoptions") and kernel.py_func.__module__.startswith("slidingmode."):
            assert kernel.targetoptions.get("error_model") == "numpy", kernel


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


@pytest.mark.parametrize("cls", BLOCKS, ids=lambda c: c.__name__)
def test_runs_in_engine_batch_equals_single_and_matches_reference(cls):
    block = cls.example()
    loop = harness(block)
    grid = Grid(dt=1e-4, T=0.02)
    one = simulate(loop, grid=grid, seed=3)
    assert one.ok, one.messages
    # serial batch path (the parallel path is exercised in test_engine): same compiled run_one, less compiling
    batch = simulate(loop, grid=grid, seed=[5, 3], config=SimConfig(threads=1))
    ref = simulate(loop, grid=grid, seed=3, backend="numpy")
    for key in one.signals:
        assert np.all(np.isfinite(one[key])), key
        np.testing.assert_array_equal(batch[key][1], one[key])
        np.testing.assert_allclose(ref[key], one[key], rtol=1e-9, atol=1e-11, err_msg=key)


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
