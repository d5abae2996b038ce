"""The virtual lab's instruments: the AFM lever and the confocal microscope (every default
in one place, SI units).

The lever's lateral factor α is what the friction-loop calibration must recover: it is
written into no file the analysis reads (only into the truth JSON beside the files).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Lever", "Microscope", "K_B", "TEMPERATURE_K", "LEVER", "MICROSCOPE"]

#: Boltzmann constant, J/K.
K_B = 1.380649e-23
#: Room temperature of the virtual lab, K.
TEMPERATURE_K = 295.0


@dataclass(frozen=True)
class Lever:
    """A colloidal-probe cantilever and its detector.

    Attributes
    ----------
    spring_constant_N_per_m : float
        Normal spring constant k (written into the JPK files, as a lab's calibration).
    sensitivity_m_per_V : float
        Vertical deflection sensitivity s (written into the files).
    lateral_factor_N_per_V : float
        Lateral calibration α (N per V of hDeflection); hidden from the analysis.
    lateral_stiffness_N_per_m : float
        Lateral stiffness of the lever at the contact (torsion + bending): the probe lags
        the stage by F_L / k_lat, and the lateral thermal noise is √(k_B T k_lat).
    temperature_K : float
        Temperature for the thermal noise.
    drift_V_per_s : float
        Slow linear drift of both deflection signals, V/s.
    offset_V, lateral_offset_V : float
        Signal offsets of vDeflection and hDeflection at t = 0, V.
    height_noise_m : float
        Noise of the measured-height (capacitive) sensor, m.
    stage_noise_m : float
        Noise of the lateral stage position sensor, m.
    sampling_rate_Hz : float
        Sampling rate of every JPK segment (a slow colloidal-probe lateral test).
    """

    spring_constant_N_per_m: float = 40.0
    sensitivity_m_per_V: float = 50e-9
    lateral_factor_N_per_V: float = 2.0e-6
    lateral_stiffness_N_per_m: float = 200.0
    temperature_K: float = TEMPERATURE_K
    drift_V_per_s: float = 1e-5
    offset_V: float = 0.05
    lateral_offset_V: float = 0.02
    height_noise_m: float = 0.2e-9
    stage_noise_m: float = 1e-9
    sampling_rate_Hz: float = 500.0

    def __post_init__(self) -> None:
        for name in ("spring_constant_N_per_m", "sensitivity_m_per_V", "lateral_factor_N_per_V",
                     "lateral_stiffness_N_per_m", "temperature_K", "sampling_rate_Hz"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"Lever.{name} must be a positive number, got {v!r}")

    @property
    def thermal_force_N(self) -> float:
        """Thermal force noise of the normal deflection, √(k_B T k), N (equipartition:
        deflection variance k_B T / k)."""
        return float(np.sqrt(K_B * self.temperature_K * self.spring_constant_N_per_m))

    @property
    def thermal_lateral_force_N(self) -> float:
        """Thermal lateral force noise, √(k_B T k_lat), N."""
        return float(np.sqrt(K_B * self.temperature_K * self.lateral_stiffness_N_per_m))

    @property
    def force_per_V(self) -> float:
        """Normal force per volt of vDeflection, k·s (N/V)."""
        return self.spring_constant_N_per_m * self.sensitivity_m_per_V


@dataclass(frozen=True)
class Microscope:
    """Confocal x-z(-t) imaging settings.

    The PSF is a Gaussian whose widths follow the textbook confocal estimates
    (``confocal.md`` §6): lateral FWHM 0.51 λ_ex / NA, axial FWHM (nominal z)
    0.88 λ_em / (n_imm − √(n_imm² − NA²)). Inside the sample a nominal z step is
    ``axial_scale`` actual metres (refractive-index mismatch, Lyakin's shallow-depth
    factor for NA and n_sample by default).

    Attributes
    ----------
    na, n_immersion, n_sample : float
        Numerical aperture, immersion (air) and sample (PDMS) refractive indices.
    wavelength_ex_m, wavelength_em_m : float
        Excitation and emission wavelengths.
    nx, nz : int
        Frame size, pixels (x columns, z rows).
    dx_m, dz_m : float
        Lateral pixel size and nominal z step.
    surface_row : float
        Row of the undeformed far-field surface (0 = top row).
    probe_column : float
        Column of the probe centre (the image follows the probe; the stage carries the
        substrate past it).
    skin_thickness_m : float
        Unlabelled surface skin: the dye is bound in the network but not within this
        distance of the free surface, so a self-contact shows as a dark line twice as thick.
    attenuation_m : float
        Depth attenuation length of the excitation in the PDMS.
    snr : float
        Bulk-PDMS signal-to-noise ratio p / √(p + b + σ_r²) (Poisson + read noise).
    background_photons, read_noise_photons, offset_counts : float
        Dark background, read noise (photons rms) and detector offset (counts).
    supersample : int
        Rendering grid points per pixel along each axis.
    axial_scale_override : float or None
        Actual / nominal z; None: from NA and the indices.
    """

    na: float = 0.85
    n_immersion: float = 1.0
    n_sample: float = 1.41
    wavelength_ex_m: float = 488e-9
    wavelength_em_m: float = 520e-9
    nx: int = 256
    nz: int = 128
    dx_m: float = 0.2e-6
    dz_m: float = 0.2e-6
    surface_row: float = 72.0
    probe_column: float = 110.0
    skin_thickness_m: float = 0.2e-6
    attenuation_m: float = 60e-6
    snr: float = 8.0
    background_photons: float = 1.0
    read_noise_photons: float = 1.5
    offset_counts: float = 100.0
    supersample: int = 4
    axial_scale_override: float | None = None

    def __post_init__(self) -> None:
        if not 0 < self.na < self.n_immersion:
            raise ValueError(f"Microscope.na must be in (0, n_immersion), got {self.na!r}")
        for name in ("dx_m", "dz_m", "snr", "skin_thickness_m", "wavelength_ex_m",
                     "wavelength_em_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"Microscope.{name} must be a positive number, got {v!r}")
        if self.nx < 16 or self.nz < 16 or self.supersample < 1:
            raise ValueError("Microscope: nx, nz >= 16 and supersample >= 1 needed")

    @property
    def axial_scale(self) -> float:
        """Actual / nominal z inside the sample."""
        if self.axial_scale_override is not None:
            return float(self.axial_scale_override)
        from afmconfocal.confocal.axial import axial_scale_factor

        return axial_scale_factor(self.na, self.n_sample, self.n_immersion, method="lyakin")

    @property
    def psf_sigma_x_m(self) -> float:
        """Lateral Gaussian σ of the PSF, m."""
        return 0.51 * self.wavelength_ex_m / self.na / 2.3548

    @property
    def psf_sigma_z_nominal_m(self) -> float:
        """Axial Gaussian σ of the PSF in nominal z, m."""
        n = self.n_immersion
        return 0.88 * self.wavelength_em_m / (n - np.sqrt(n * n - self.na ** 2)) / 2.3548


#: The default lever and microscope of the virtual lab.
LEVER = Lever()
MICROSCOPE = Microscope()
