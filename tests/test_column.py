"""Tests of shakenv.column.Column: validation, constructors, derived quantities."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from shakenv.column import Column


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("bad", [0, -3, 1.5, True, False, "a", None, math.nan, math.inf])
def test_bad_n_beads(bad):
    with pytest.raises(ValueError, match=r"n_beads must be an integer >= 1"):
        Column(n_beads=bad)


def test_integral_float_n_beads_is_accepted_as_int():
    col = Column(n_beads=60.0)
    assert col.n_beads == 60 and type(col.n_beads) is int
    assert Column(n_beads=np.int64(7)).n_beads == 7


FIELDS = [("length", "m"), ("kappa", "m²/s²"), ("gravity", "m/s²")]


@pytest.mark.parametrize("field,unit", FIELDS)
@pytest.mark.parametrize("bad", [0.0, -1.0, -1e-300])
def test_positive_fields_out_of_range(field, unit, bad):
    with pytest.raises(ValueError, match=rf"{field} must be finite and > 0 {unit}"):
        Column(**{field: bad})


@pytest.mark.parametrize("field", ["length", "kappa", "beta", "gravity"])
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, "a", None])
def test_fields_not_finite(field, bad):
    # Non-finite or non-numeric values: the message names the field and asks for a finite
    # real number (the numeric range is given for finite out-of-range values).
    with pytest.raises(ValueError, match=rf"^{field} must be (a )?finite"):
        Column(**{field: bad})


@pytest.mark.parametrize("bad", [-1.0, -1e-12])
def test_beta_negative(bad):
    with pytest.raises(ValueError, match=r"beta must be finite and >= 0 m²/s"):
        Column(beta=bad)


def test_beta_zero_is_allowed():
    assert Column(beta=0.0).damping_constant == 0.0


def test_unrepresentable_derived_quantities_are_rejected():
    with pytest.raises(ValueError, match="hertz_constant|static compressions|static overlap"):
        Column(kappa=1e300, length=1e-100)


def test_frozen_and_replace_revalidates():
    col = Column.paper()
    with pytest.raises(dataclasses.FrozenInstanceError):
        col.beta = 1.0  # type: ignore[misc]
    assert col.replace(beta=10.0).beta == 10.0
    with pytest.raises(ValueError, match="beta"):
        col.replace(beta=-1.0)


# ----------------------------------------------------------------------------- constructors
def test_paper_scene():
    col = Column.paper()
    assert (col.n_beads, col.length, col.kappa, col.beta, col.gravity) == (
        60, 0.6, 2.8e4, 127.0, 9.81)
    assert col == Column()  # the defaults are the paper's scene
    assert Column.paper(n_beads=100).n_beads == 100
    assert "beta=127" in col.describe()


def test_from_material_rubber():
    col = Column.from_material(young_modulus=4e7, poisson_ratio=0.3, density=1000.0,
                               length=0.6)
    # kappa = 2 Y / (pi rho (1 - nu²)) = 27981 m²/s²; the paper quotes 2.8e4 (2 digits): 1%.
    assert col.kappa == pytest.approx(2.8e4, rel=0.01)
    assert col.kappa == pytest.approx(2 * 4e7 / (math.pi * 1000.0 * (1 - 0.09)), rel=1e-15)
    assert col.beta == 0.0
    # beta = (3/2) A kappa for the dissipative material time A (s)
    damped = Column.from_material(4e7, 0.3, 1000.0, 0.6, dissipation_time=1e-3)
    assert damped.beta == pytest.approx(1.5e-3 * damped.kappa, rel=1e-15)


@pytest.mark.parametrize("kwargs,field", [
    ({"young_modulus": -1.0}, "young_modulus"),
    ({"poisson_ratio": 0.6}, "poisson_ratio"),
    ({"poisson_ratio": -1.0}, "poisson_ratio"),
    ({"density": 0.0}, "density"),
    ({"dissipation_time": -1.0}, "dissipation_time"),
])
def test_from_material_validation(kwargs, field):
    args = {"young_modulus": 4e7, "poisson_ratio": 0.3, "density": 1000.0, "length": 0.6}
    args.update(kwargs)
    with pytest.raises(ValueError, match=field):
        Column.from_material(**args)


# ----------------------------------------------------------------------------- derived
def test_radius_and_constants():
    col = Column.paper()
    assert col.radius == pytest.approx(0.005, rel=1e-15)  # L / (2 N)
    r = col.length / (2 * col.n_beads)
    assert col.hertz_constant == pytest.approx(col.kappa / (4 * math.sqrt(2) * r**2.5),
                                               rel=1e-14)
    assert col.damping_constant == pytest.approx(col.beta / (4 * math.sqrt(2) * r**2.5),
                                                 rel=1e-14)


def test_static_compressions_carry_the_weight():
    col = Column.paper()
    xi = col.static_compressions
    assert xi.shape == (60,)
    assert not xi.flags.writeable
    # Contact k carries N - k beads: c Xi_k^{3/2} = (N - k) g, to rounding (1e-13 relative).
    loads = (col.n_beads - np.arange(col.n_beads)) * col.gravity
    np.testing.assert_allclose(col.hertz_constant * xi**1.5, loads, rtol=1e-13)
    np.testing.assert_allclose(col.static_loads, loads, rtol=0)
    # Recomputed from the formula Xi_k = ((N - k) g / c)^{2/3}; docs/physics.md quotes ~35 um at
    # the bottom and ~2.3 um at the top (2 digits, so 2%).
    assert xi[0] == pytest.approx((60 * 9.81 / col.hertz_constant) ** (2 / 3), rel=1e-14)
    assert xi[0] == pytest.approx(35e-6, rel=0.02)
    assert xi[-1] == pytest.approx(2.3e-6, rel=0.02)
    assert np.all(np.diff(xi) < 0)


def test_top_compression_scales_like_n_to_minus_five_thirds():
    # Xi_top = (g / c)^{2/3} with c ~ r^{-5/2} ~ N^{5/2}: Xi_top ~ N^{-5/3} exactly.
    a, b = Column.paper(60), Column.paper(480)
    ratio = a.static_compressions[-1] / b.static_compressions[-1]
    assert ratio == pytest.approx(8 ** (5 / 3), rel=1e-12)


def test_theory_scales():
    col = Column.paper()
    ell = (col.kappa * col.length**5 / col.gravity) ** (1 / 6)
    t = (col.length**5 / (col.gravity * col.kappa**2)) ** (1 / 3)
    assert col.length_scale == pytest.approx(ell, rel=1e-15)
    assert col.time_scale == pytest.approx(t, rel=1e-15)
    # T = ell² / kappa (consistency of the two scales, exact algebra)
    assert col.time_scale == pytest.approx(col.length_scale**2 / col.kappa, rel=1e-14)


def test_linear_coefficients():
    col = Column.paper()
    xi = col.static_compressions
    np.testing.assert_allclose(col.linear_stiffnesses, 1.5 * col.hertz_constant * np.sqrt(xi),
                               rtol=1e-15)
    np.testing.assert_allclose(col.linear_dampings, col.damping_constant * np.sqrt(xi),
                               rtol=1e-15)
    # docs/physics.md §5: sqrt(s_0) ~ 5e3 rad/s, d_0 ~ 7.5e4 1/s at N = 60 (2 digits).
    assert math.sqrt(col.linear_stiffnesses[0]) == pytest.approx(5e3, rel=0.05)
    assert col.linear_dampings[0] == pytest.approx(7.5e4, rel=0.02)
