"""Mittag-Leffler against closed forms, Oustaloup against s^alpha."""
import numpy as np
import pytest
from scipy import signal
from scipy.special import erfcx

from fo_control_ros.fractional import mittag_leffler, oustaloup, oustaloup_zpk


def test_mittag_leffler_half_is_erfcx():
    x = np.concatenate((np.linspace(0.0, 10.0, 1001), np.geomspace(1e-8, 1e4, 400)))
    rel = np.max(np.abs(mittag_leffler(-x, 0.5) - erfcx(x)) / erfcx(x))
    print(f'E_1/2(-x) vs erfcx(x): max rel. error {rel:.1e}')
    assert rel <= 1e-12


def test_mittag_leffler_closed_forms_and_series():
    z = np.linspace(-5.0, 2.0, 141)
    assert np.max(np.abs(mittag_leffler(z, 1.0) - np.exp(z)) / np.exp(z)) <= 1e-13
    x = np.linspace(0.0, 3.0, 61)
    assert np.max(np.abs(mittag_leffler(-x ** 2, 2.0) - np.cos(x))) <= 1e-13
    # E_{1,2}(z) = (e^z - 1)/z
    zz = np.linspace(-3.0, 3.0, 60) + 0.01
    assert np.max(np.abs(mittag_leffler(zz, 1.0, 2.0) - np.expm1(zz) / zz)) <= 1e-13
    small = np.linspace(-1.0, 1.0, 81)
    for a in (0.3, 0.5, 0.9):
        lib = mittag_leffler(small, a)
        ser = mittag_leffler(small, a, method='series')
        assert np.max(np.abs(lib - ser) / np.abs(lib)) <= 1e-12


@pytest.mark.parametrize('alpha', (0.3, 0.5, 0.7, 0.9, -0.5))
def test_oustaloup_n5_two_decades_inside(alpha):
    wb, wh, N = 1e-3, 1e3, 5
    A, B, C, D = oustaloup(alpha, wb, wh, N)
    assert A.shape == (2 * N + 1, 2 * N + 1)
    assert np.all(np.linalg.eigvals(A).real < 0)
    w = np.geomspace(wb * 100, wh / 100, 400)
    _, H = signal.freqresp((A, B, C, D), w)
    ratio = H.ravel() / (1j * w) ** alpha
    db = np.max(np.abs(20 * np.log10(np.abs(ratio))))
    deg = np.max(np.abs(np.degrees(np.angle(ratio))))
    print(f'Oustaloup s^{alpha}, N={N} on [{wb}, {wh}]: within [{wb * 100}, {wh / 100}] '
          f'max {db:.3f} dB, {deg:.3f} deg')
    assert db <= 0.1 and deg <= 1.0


def test_oustaloup_zpk_interlaced():
    z, p, k = oustaloup_zpk(0.5, 0.1, 100.0, 3)
    assert len(z) == len(p) == 7 and k == pytest.approx(100.0 ** 0.5)
    assert np.all(np.diff(-z) > 0) and np.all(-z < -p)    # zero before its pole
