"""Compute the spectral sensitivity table Cycles' thin-film Fresnel reads (5.0 and later) and
write it where the native lobes find it (``fitting/lobes/native/tables/thin_film_5_0.json``).

Belcour and Barla (2017, "A Practical Extension to Microfacet Theory for the Modeling of Varying
Iridescence", section 4) integrate the film's reflectance, a Fourier series in the optical path
difference (OPD), against the colour matching functions in closed form: each term needs the
Fourier transform of a channel's sensitivity as a function of wavenumber nu = 1 / lambda,

    S_c(OPD) = sum_j w_c(nu_j) exp(-2 pi i nu_j OPD) / sum_j w_c(nu_j),
    w_c(nu) = sum_k M[c, k] cmf_k(1 / nu) / nu^2    (d lambda = d nu / nu^2),

with cmf the CIE 1931 2 degree observer and M the XYZ to scene-linear matrix. Cycles builds the
same (its ``intern/cycles/doc/precompute`` and ``ShaderManager`` read for this, nothing copied):
1022 wavenumbers nu_j = j pi / 60 per micrometre, the CMFs between their tabulated nanometres
by a not-a-knot cubic spline through the table padded with a zero at 359 and 831 nm, a real
FFT (512 OPDs, OPD_k = k / 511 * 60 / (2 pi) micrometres, which the kernel reads at
2 pi OPD / 60000 nm), the real and imaginary parts each normalised by the channel's
zero-frequency term. M is Blender's default scene-linear space's, Linear Rec.709: its OCIO
config (``datafiles/colormanagement/config.ocio``, 4.5 to 5.3 alike) reaches it from CIE XYZ D65
by the matrix below, which Cycles recovers from the config at run time (``init_xyz_transforms``;
with the normalisation only each row's direction matters).

Needs ``colour-science`` (for the CIE table) and ``scipy``, which the add-on does not:

    python -m pip install --target /tmp/colourpkg colour-science scipy
    PYTHONPATH=/tmp/colourpkg .venv/bin/python bench/thin_film_table.py
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from fitting.lobes.native import thin_film

OUT = Path(__file__).resolve().parents[1] / "fitting" / "lobes" / "native" / "tables" / "thin_film_5_0.json"
#: CIE XYZ (D65) -> Linear Rec.709 (the film's 4.2 form converts with the same matrix).
XYZ_TO_REC709 = np.array(thin_film.XYZ_TO_REC709)
#: Samples of the wavenumber grid (a real FFT of them has 512 terms) and its end (1 / um).
SAMPLES = 1022
END = np.pi * (SAMPLES - 1) / 60.0


def sensitivity(matrix: np.ndarray = XYZ_TO_REC709) -> tuple[np.ndarray, np.ndarray]:
    """(real, imaginary) parts of S_c at the 512 OPDs, shape (3, 512) each."""
    import colour
    from scipy.interpolate import CubicSpline

    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    wavelengths = np.concatenate([[cmfs.wavelengths[0] - 1.0], cmfs.wavelengths, [cmfs.wavelengths[-1] + 1.0]])
    values = np.concatenate([np.zeros((1, 3)), cmfs.values, np.zeros((1, 3))])
    nu = np.maximum(np.linspace(0.0, END, SAMPLES), 1e-40)
    spline = CubicSpline(wavelengths, values, extrapolate=False)
    weights = np.nan_to_num(spline(1000.0 / nu)) / (nu * nu)[:, None]  # (SAMPLES, 3): x, y, z
    spectrum = np.fft.rfft(weights, axis=0) @ matrix.T  # (512, 3): r, g, b
    dc = spectrum[0].real
    return (spectrum.real / dc).T, (spectrum.imag / dc).T


def main() -> int:
    re, im = sensitivity()
    OUT.write_text(json.dumps({"re": np.round(re, 8).tolist(), "im": np.round(im, 8).tolist()}) + "\n")
    print(f"wrote {OUT}: {re.shape[1]} OPDs, S(0) = {re[:, 0]}, |S| at 1 um = {np.hypot(re, im)[:, 54]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
