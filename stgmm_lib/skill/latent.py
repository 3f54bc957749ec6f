"""The latent skill model of thesis chapter 4: PCA with Varimax, Magnitude of Contribution, latent GMM and GMR.

Pipeline (thesis 2.4.3 and 4.3.4), :func:`build_skill_model`:

1. the demonstrations' joint trajectories (degrees) are aligned in time (each resampled to the same number
   of samples over its duration; the time axis is the mean duration, s) and stacked;
2. PCA of the covariance matrix of the six joints; the components are kept up to 98 % of the variance
   (the smallest number whose cumulative share reaches the threshold); the loadings are rotated by
   Varimax with Kaiser normalisation (SPSS's default) for Table B9.1;
3. the Magnitude of Contribution of each joint (eq. 2.15) from the unrotated raw loadings and the
   eigenvalues, normalised to percentages (Table 2); the non-principal joints are those with the lowest
   MoC whose cumulative MoC stays under 25 %;
4. a GMM on (time, latent scores) with K chosen by BIC (EM initialised by K-means,
   :func:`stgmm_lib.mixture.fit_gmm`), re-projected to joint space through the PCA (the covariance of
   the discarded components is added so the joint-space covariances stay positive definite);
   BIC counts the samples the demonstrations carry independently, not the 200 resampled per demonstration
   (see *Sample size of the criterion* below);
5. GMR of the joints on time (:func:`stgmm_lib.gmr.regress`) gives the generalized trajectory and its covariance.

Sample size of the criterion
----------------------------
BIC (eq. 2.4) sums one log-likelihood term per sample and charges ``T ln N`` for N independent samples. The
aligned demonstrations are smooth: a demonstration's deviation from the mean demonstration persists for a good
part of the reach, so neighbouring samples repeat each other, and counting the 6 x 200 resampled samples as
independent makes every extra Gaussian pay (BIC selects the top of the range, and the count depends on the
resampling density, not on the demonstrations). The kit computes BIC on the effective sample size
``N_eff = N / tau`` (:func:`criterion_sample_size`), with ``tau`` the integrated autocorrelation time
(:func:`integrated_autocorrelation_time`) of the terms BIC sums -- the per-sample log-likelihoods of the fit with
all samples counted, as deviations from their mean over the demonstrations at the same instant (the time profile
they share is structure, not sampling noise) -- and ``fit_gmm(..., n_effective=N_eff)`` weighs the
log-likelihood by ``N_eff / N`` and charges ``T ln N_eff``. ``N_eff`` does not depend on how densely the
demonstrations are resampled. ``build_skill_model(n_effective=None)`` is the thesis's criterion with every
sample counted.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from stgmm_lib.gmr import regress
from stgmm_lib.mixture import GMM, fit_gmm
from stgmm_lib.robot.kinematics import JOINT_NAMES

__all__ = [
    "PCAResult",
    "SkillModel",
    "pca",
    "varimax",
    "magnitude_of_contribution",
    "non_principal_joints",
    "table_2",
    "table_b9_1",
    "table_b9_2",
    "align_demonstrations",
    "build_skill_model",
    "SkillModelSettings",
    "skill_model_settings",
    "integrated_autocorrelation_time",
    "criterion_sample_size",
    "trajectory_smoothness",
    "trajectory_quality",
    "SKILL_MODEL_FILE",
    "JOINT_LABELS",
]

SKILL_MODEL_FILE = "skill_model.npz"
"""File name of the skill model in a run's data folder (written by notebook 06, read by notebook 07)."""

JOINT_LABELS: tuple[str, ...] = JOINT_NAMES
"""Row labels of the joints in Tables 2, B9.2 (the RV-2F joints J1-J6)."""


@dataclass(frozen=True)
class PCAResult:
    """Principal component analysis of a covariance matrix (SPSS "Covariance" extraction).

    Attributes
    ----------
    mean : numpy.ndarray, shape (p,)
        Variable means (data units).
    std : numpy.ndarray, shape (p,)
        Variable standard deviations (ddof=1, data units).
    eigenvalues : numpy.ndarray, shape (p,)
        Eigenvalues of the covariance matrix, descending (data units squared).
    eigenvectors : numpy.ndarray, shape (p, p)
        Unit eigenvectors in columns; each column's largest-magnitude entry is positive.
    n_components : int
        Number of components kept.
    threshold : float
        Variance share the kept components had to reach (0-1).
    """

    mean: np.ndarray
    std: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    n_components: int
    threshold: float

    @property
    def explained_ratio(self) -> np.ndarray:
        """Share of the total variance per component (0-1), shape (p,)."""
        return self.eigenvalues / self.eigenvalues.sum()

    @property
    def raw_loadings(self) -> np.ndarray:
        """Unrotated raw component matrix ``v_j sqrt(lambda_j)`` of the kept components, shape (p, k), data units."""
        k = self.n_components
        return self.eigenvectors[:, :k] * np.sqrt(self.eigenvalues[:k])

    @property
    def rescaled_loadings(self) -> np.ndarray:
        """Raw loadings divided by each variable's standard deviation (correlations), shape (p, k)."""
        return self.raw_loadings / self.std[:, None]

    def scores(self, X: np.ndarray) -> np.ndarray:
        """Centred latent scores ``(X - mean) V_k``, shape (N, k), data units."""
        return (np.asarray(X, dtype=float) - self.mean) @ self.eigenvectors[:, : self.n_components]

    def reconstruct(self, scores: np.ndarray) -> np.ndarray:
        """Back-projection ``mean + scores V_k^T``, shape (N, p)."""
        return self.mean + np.asarray(scores, dtype=float) @ self.eigenvectors[:, : self.n_components].T


def pca(X: np.ndarray, *, threshold: float = 0.98) -> PCAResult:
    """PCA of the covariance matrix, keeping components up to a share of the variance.

    Parameters
    ----------
    X : array_like, shape (N, p)
        Observations in rows (e.g. stacked joint angles, degrees).
    threshold : float
        Keep the smallest number of components whose cumulative variance share reaches ``threshold``
        (thesis: 0.98).

    Returns
    -------
    PCAResult

    Raises
    ------
    ValueError
        If X is not a finite 2-D array with at least 2 rows, a variable is constant, or the threshold
        is not in (0, 1].
    """
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[0] < 2 or not np.all(np.isfinite(X)):
        raise ValueError(f"X must be a finite array of shape (N >= 2, p), got shape {X.shape}")
    if not 0.0 < threshold <= 1.0:
        raise ValueError(f"threshold must be in (0, 1], got {threshold}")
    std = X.std(axis=0, ddof=1)
    if np.any(std <= 0):
        raise ValueError(f"variables {np.flatnonzero(std <= 0).tolist()} are constant; PCA needs variation in every column")
    values, vectors = np.linalg.eigh(np.cov(X, rowvar=False))
    order = np.argsort(values)[::-1]
    values, vectors = np.clip(values[order], 0.0, None), vectors[:, order]
    signs = np.sign(vectors[np.argmax(np.abs(vectors), axis=0), np.arange(vectors.shape[1])])
    vectors = vectors * signs
    cumulative = np.cumsum(values) / values.sum()
    k = int(np.searchsorted(cumulative, threshold - 1e-12) + 1)
    return PCAResult(X.mean(axis=0), std, values, vectors, min(k, X.shape[1]), threshold)


def varimax(loadings: np.ndarray, *, normalize: bool = True, max_iter: int = 100_000, tol: float = 1e-13) -> tuple[np.ndarray, np.ndarray]:
    """Varimax rotation (Kaiser 1958) of a loading matrix.

    The rotation maximises the variance of the squared (Kaiser-normalised) loadings per column, by the
    usual SVD iteration ``R <- U V^T`` with ``U S V^T = svd(L^T (B^3 - B diag(1^T B^2) / p))``, ``B = L R``.

    Parameters
    ----------
    loadings : array_like, shape (p, k)
    normalize : bool
        Kaiser normalisation: rows scaled to unit length before rotating and scaled back after (SPSS default).
    max_iter : int
    tol : float
        Stop when no entry of the rotation matrix changes by more than ``tol`` in an iteration. (The
        usual stop on the relative growth of ``sum(S)``, as in R's ``varimax`` and ``factor_analyzer``,
        halts the slowly converging iteration early: loadings can still be 1e-6 off the fixed point.)

    Returns
    -------
    rotated : numpy.ndarray, shape (p, k)
    rotation : numpy.ndarray, shape (k, k)
        Orthogonal matrix with ``rotated = loadings @ rotation``.
    """
    L = np.asarray(loadings, dtype=float)
    if L.ndim != 2 or not np.all(np.isfinite(L)):
        raise ValueError(f"loadings must be a finite 2-D array, got shape {L.shape}")
    p, k = L.shape
    if k < 2:
        return L.copy(), np.eye(k)
    norms = np.sqrt((L**2).sum(axis=1)) if normalize else np.ones(p)
    if np.any(norms <= 0):
        raise ValueError("a row of the loading matrix is all zero; Kaiser normalisation is undefined")
    A = L / norms[:, None]
    R = np.eye(k)
    for _ in range(max_iter):
        B = A @ R
        U, _, Vt = np.linalg.svd(A.T @ (B**3 - B * (B**2).sum(axis=0) / p))
        R, R_old = U @ Vt, R
        if np.abs(R - R_old).max() < tol:
            break
    return (A @ R) * norms[:, None], R


def magnitude_of_contribution(loadings: np.ndarray, eigenvalues: np.ndarray) -> np.ndarray:
    """Magnitude of Contribution of each variable to the latent space (thesis eq. 2.15), in percent.

    ``MoC(J_i) = sqrt(sum_j (w_ji lambda_j)^2)`` over the kept components ``j``, normalised so that the
    joints' MoC sum to 100 %.

    Parameters
    ----------
    loadings : array_like, shape (p, k)
        Component matrix ``w`` (the thesis uses SPSS's unrotated raw component matrix, Table B9.2).
    eigenvalues : array_like, shape (k,) or longer
        Eigenvalues ``lambda``; only the first ``k`` are used.

    Returns
    -------
    numpy.ndarray, shape (p,)
        MoC per variable, percent.
    """
    W = np.asarray(loadings, dtype=float)
    lam = np.asarray(eigenvalues, dtype=float).ravel()
    if W.ndim != 2 or lam.size < W.shape[1] or not (np.all(np.isfinite(W)) and np.all(np.isfinite(lam))):
        raise ValueError(f"loadings must be a finite (p, k) array and eigenvalues hold at least k values; "
                         f"got shapes {W.shape} and {lam.shape}")
    moc = np.sqrt(((W * lam[: W.shape[1]]) ** 2).sum(axis=1))
    if moc.sum() <= 0:
        raise ValueError("all loadings are zero")
    return 100.0 * moc / moc.sum()


def non_principal_joints(moc_percent: np.ndarray, *, threshold_percent: float = 25.0) -> tuple[int, ...]:
    """Indices of the non-principal joints: lowest MoC first, while their cumulative MoC stays under the threshold.

    Parameters
    ----------
    moc_percent : array_like, shape (p,)
    threshold_percent : float
        Thesis 4.3.4: 25 %.

    Returns
    -------
    tuple of int
        Joint indices (0-based) in increasing order.
    """
    moc = np.asarray(moc_percent, dtype=float)
    order = np.argsort(moc, kind="stable")
    cumulative = np.cumsum(moc[order])
    return tuple(sorted(int(i) for i in order[cumulative < threshold_percent]))


def table_2(moc_percent: np.ndarray, joint_names: Sequence[str] = JOINT_LABELS) -> pd.DataFrame:
    """Table 2: MoC per joint in percent, one row ``"MoC Values"``, columns J1-J6."""
    return pd.DataFrame([np.asarray(moc_percent, dtype=float)], index=pd.Index(["MoC Values"], name="row"),
                        columns=list(joint_names))


_B9_1_GROUPS = ("Initial Eigenvalues", "Extraction Sums of Squared Loadings", "Rotation Sums of Squared Loadings")


def table_b9_1(result: PCAResult, rotated_loadings: np.ndarray) -> pd.DataFrame:
    """Table B9.1 "Total Variance Explained" in SPSS's layout (raw covariance extraction).

    Columns ``"<group> | Total"``, ``"<group> | % of Variance"``, ``"<group> | Cumulative %"`` for the
    groups Initial Eigenvalues, Extraction Sums of Squared Loadings and Rotation Sums of Squared
    Loadings; rows ``"1" ... "p"`` (components); the extraction and rotation cells of components not
    kept are NaN. Percentages are of the total variance.
    """
    p, k = result.eigenvalues.size, result.n_components
    total = result.eigenvalues.sum()
    rotated_ss = (np.asarray(rotated_loadings, dtype=float) ** 2).sum(axis=0)
    columns: dict[str, np.ndarray] = {}
    for group, values in zip(_B9_1_GROUPS, (result.eigenvalues, result.eigenvalues[:k], rotated_ss), strict=True):
        full = np.full(p, np.nan)
        full[: values.size] = values
        share = 100.0 * full / total
        columns[f"{group} | Total"] = full
        columns[f"{group} | % of Variance"] = share
        columns[f"{group} | Cumulative %"] = np.where(np.isnan(full), np.nan, np.nancumsum(share))
    return pd.DataFrame(columns, index=pd.Index([str(i + 1) for i in range(p)], name="Component"))


def table_b9_2(result: PCAResult, joint_names: Sequence[str] = JOINT_LABELS) -> pd.DataFrame:
    """Table B9.2 "Component Matrix" (unrotated) in SPSS's layout: ``"Raw | j"`` and ``"Rescaled | j"`` columns."""
    k = result.n_components
    data = {f"Raw | {j + 1}": result.raw_loadings[:, j] for j in range(k)}
    data.update({f"Rescaled | {j + 1}": result.rescaled_loadings[:, j] for j in range(k)})
    return pd.DataFrame(data, index=pd.Index(list(joint_names), name="row"))


def align_demonstrations(
    demonstrations: Sequence[tuple[np.ndarray, np.ndarray]], *, n_points: int = 200
) -> tuple[np.ndarray, np.ndarray]:
    """Resample demonstrations to a common time base.

    Parameters
    ----------
    demonstrations : sequence of (time_s (N_i,), q_deg (N_i, 6))
    n_points : int
        Samples per demonstration after resampling.

    Returns
    -------
    time_s : numpy.ndarray, shape (n_points,)
        Common time axis from 0 to the mean duration, s.
    q_deg : numpy.ndarray, shape (n_demos, n_points, 6)
        Each demonstration linearly interpolated at the same phase (fraction of its own duration).
    """
    if len(demonstrations) < 2:
        raise ValueError(f"at least 2 demonstrations are needed, got {len(demonstrations)}")
    if n_points < 10:
        raise ValueError(f"n_points must be at least 10, got {n_points}")
    phase = np.linspace(0.0, 1.0, n_points)
    aligned, durations = [], []
    for i, (t, q) in enumerate(demonstrations):
        t, q = np.asarray(t, dtype=float), np.asarray(q, dtype=float)
        if t.ndim != 1 or q.shape != (t.size, 6) or t.size < 2 or np.any(np.diff(t) <= 0):
            raise ValueError(f"demonstration {i}: need increasing times (N,) and joint angles (N, 6), got {t.shape}, {q.shape}")
        s = (t - t[0]) / (t[-1] - t[0])
        aligned.append(np.stack([np.interp(phase, s, q[:, j]) for j in range(6)], axis=1))
        durations.append(t[-1] - t[0])
    return phase * float(np.mean(durations)), np.stack(aligned)


def _time_and_scores(time_s: np.ndarray, aligned_deg: np.ndarray, result: PCAResult) -> np.ndarray:
    """Stack (time s, latent scores deg) of aligned demonstrations (n_demos, n_points, 6): shape (n_demos * n_points, 1 + k)."""
    t = np.tile(time_s, aligned_deg.shape[0])
    return np.column_stack([t, result.scores(aligned_deg.reshape(-1, 6))])


def _affine_gmm(gmm: GMM, shift: np.ndarray, A: np.ndarray, extra_cov: np.ndarray | None = None) -> GMM:
    """Mixture of ``y = shift + A x`` for ``x`` distributed as ``gmm`` (plus an optional extra covariance)."""
    means = shift + gmm.means @ A.T
    covs = A @ gmm.covariances @ A.T
    if extra_cov is not None:
        covs = covs + extra_cov
    return GMM(gmm.weights, means, 0.5 * (covs + np.swapaxes(covs, 1, 2)))


@dataclass(frozen=True, eq=False)
class SkillModel:
    """Latent skill model of a set of joint-space demonstrations (see the module docstring).

    Angles are Mitsubishi joint angles in degrees, time in seconds from the start of the reach.

    Attributes
    ----------
    pca : PCAResult
    rotated_loadings : numpy.ndarray, shape (6, k)
        Varimax-rotated raw loadings.
    moc_percent : numpy.ndarray, shape (6,)
        Magnitude of Contribution per joint, percent (Table 2).
    non_principal : tuple of int
        Non-principal joints (0-based).
    latent_gmm : GMM
        Mixture over (time s, latent scores deg), dimension 1 + k.
    joint_gmm : GMM
        The latent mixture re-projected to (time s, J1..J6 deg), dimension 7.
    residual_covariance : numpy.ndarray, shape (6, 6)
        Covariance of the discarded components, ``V_d diag(lambda_d) V_d^T`` (deg^2), added to every
        re-projected Gaussian so the joint-space covariances stay positive definite.
    bic : pandas.Series
        The criterion per evaluated K: BIC on the effective sample size (``n_effective``).
    time_s : numpy.ndarray, shape (n_points,)
        Common time axis of the aligned demonstrations, s.
    demonstrations_deg : numpy.ndarray, shape (n_demos, n_points, 6)
        Aligned demonstrations, degrees.
    joint_names : tuple of str
    n_effective : float
        Sample size of the criterion (``n_demos * n_points`` when every sample counts).
    bic_all_samples : pandas.Series
        Eq. 2.4 with every sample counted as independent, per evaluated K (the thesis's criterion).
    """

    pca: PCAResult
    rotated_loadings: np.ndarray
    moc_percent: np.ndarray
    non_principal: tuple[int, ...]
    latent_gmm: GMM
    joint_gmm: GMM
    residual_covariance: np.ndarray
    bic: pd.Series
    time_s: np.ndarray
    demonstrations_deg: np.ndarray
    joint_names: tuple[str, ...] = field(default=JOINT_LABELS)
    n_effective: float = 0.0
    bic_all_samples: pd.Series = field(default_factory=lambda: pd.Series(dtype=float, name="bic"))

    @property
    def duration_s(self) -> float:
        """Duration of the generalized reach (mean demonstration duration), s."""
        return float(self.time_s[-1])

    @property
    def n_components(self) -> int:
        """Number of principal components kept (latent dimension without time)."""
        return self.pca.n_components

    def latent_data(self) -> np.ndarray:
        """(time, latent scores) of every aligned demonstration sample, shape (n_demos * n_points, 1 + k)."""
        return _time_and_scores(self.time_s, self.demonstrations_deg, self.pca)

    def generalized_trajectory(self, dt: float | None = None, *, covariance: str = "total") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """GMR of the joints on time.

        Parameters
        ----------
        dt : float, optional
            Sampling interval, s; default the aligned demonstrations' time axis.
        covariance : {"total", "calinon"}
            Passed to :func:`stgmm_lib.gmr.regress`.

        Returns
        -------
        time_s : numpy.ndarray, shape (M,)
        mean_deg : numpy.ndarray, shape (M, 6)
        cov_deg2 : numpy.ndarray, shape (M, 6, 6)
        """
        if dt is None:
            t = self.time_s
        else:
            if not dt > 0:
                raise ValueError(f"dt must be positive, got {dt}")
            t = np.arange(0.0, self.duration_s + 1e-12, dt)
            if t[-1] < self.duration_s - 1e-9:
                t = np.append(t, self.duration_s)
        mean, cov = regress(self.joint_gmm, t, in_dims=(0,), out_dims=tuple(range(1, 7)), covariance=covariance)
        return t, mean, cov

    def generalized_q_rad(self, dt: float) -> np.ndarray:
        """Generalized joint trajectory in radians sampled every ``dt`` s, shape (M, 6) (e.g. for PyBullet)."""
        return np.radians(self.generalized_trajectory(dt)[1])

    def save(self, path: str | Path) -> Path:
        """Save as a NumPy ``.npz`` archive (no pickled objects); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        p = self.pca
        arrays = {
            "pca_mean": p.mean, "pca_std": p.std, "pca_eigenvalues": p.eigenvalues, "pca_eigenvectors": p.eigenvectors,
            "pca_n_components": np.array(p.n_components), "pca_threshold": np.array(p.threshold),
            "rotated_loadings": self.rotated_loadings, "moc_percent": self.moc_percent,
            "non_principal": np.array(self.non_principal, dtype=int),
            "residual_covariance": self.residual_covariance,
            "bic_k": self.bic.index.to_numpy(dtype=int), "bic_value": self.bic.to_numpy(dtype=float),
            "time_s": self.time_s, "demonstrations_deg": self.demonstrations_deg,
            "joint_names": np.array(self.joint_names), "n_effective": np.array(self.n_effective),
            "bic_all_k": self.bic_all_samples.index.to_numpy(dtype=int),
            "bic_all_value": self.bic_all_samples.to_numpy(dtype=float),
        }
        for name, gmm in (("latent", self.latent_gmm), ("joint", self.joint_gmm)):
            arrays.update({f"{name}_weights": gmm.weights, f"{name}_means": gmm.means, f"{name}_covariances": gmm.covariances})
        with path.open("wb") as handle:
            np.savez(handle, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "SkillModel":
        """Load a model written by :meth:`save`.

        Raises
        ------
        ValueError
            If the file is missing, not an ``.npz`` archive, or lacks an entry (naming the file).
        """
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {key: z[key] for key in z.files}
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: cannot be read as a skill model archive ({exc})") from exc
        try:
            p = PCAResult(data["pca_mean"], data["pca_std"], data["pca_eigenvalues"], data["pca_eigenvectors"],
                          int(data["pca_n_components"]), float(data["pca_threshold"]))
            gmms = {name: GMM(data[f"{name}_weights"], data[f"{name}_means"], data[f"{name}_covariances"])
                    for name in ("latent", "joint")}
            return cls(p, data["rotated_loadings"], data["moc_percent"], tuple(int(i) for i in data["non_principal"]),
                       gmms["latent"], gmms["joint"], data["residual_covariance"],
                       pd.Series(data["bic_value"], index=pd.Index(data["bic_k"], name="k"), name="bic"),
                       data["time_s"], data["demonstrations_deg"], tuple(str(s) for s in data["joint_names"]),
                       float(data["n_effective"]),
                       pd.Series(data["bic_all_value"], index=pd.Index(data["bic_all_k"], name="k"), name="bic"))
        except KeyError as exc:
            raise ValueError(f"{path}: not a skill model archive, entry {exc} is missing") from exc

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SkillModel):
            return NotImplemented
        names = [f.name for f in fields(self)]
        return all(_equal(getattr(self, n), getattr(other, n)) for n in names)


def _equal(a: object, b: object) -> bool:
    if isinstance(a, GMM):
        return all(np.array_equal(getattr(a, n), getattr(b, n)) for n in ("weights", "means", "covariances"))
    if isinstance(a, PCAResult):
        return all(_equal(getattr(a, f.name), getattr(b, f.name)) for f in fields(a))
    if isinstance(a, pd.Series):
        return a.equals(b)
    return bool(np.array_equal(np.asarray(a), np.asarray(b)))


def integrated_autocorrelation_time(series: np.ndarray) -> float:
    """Integrated autocorrelation time of repeated series, in samples.

    ``tau = 1 + 2 sum_{l >= 1} rho(l)``: a mean of N samples of the series varies as one of ``N / tau``
    independent samples. Each series (row) is centred, the autocovariance is the usual biased estimate pooled
    over the rows, and the sum is truncated by Geyer's (1992) initial monotone sequence (the sums of
    neighbouring pairs ``rho(2m) + rho(2m + 1)`` while they are positive, made non-increasing).

    Parameters
    ----------
    series : array_like, shape (n_series, n_samples)
        E.g. one row per demonstration.

    Returns
    -------
    float
        ``tau``, between 1 (independent samples) and ``n_samples``.
    """
    x = np.asarray(series, dtype=float)
    if x.ndim != 2 or x.shape[1] < 4 or not np.all(np.isfinite(x)):
        raise ValueError(f"series must be a finite array of shape (n_series, n_samples >= 4), got shape {x.shape}")
    x = x - x.mean(axis=1, keepdims=True)
    n = x.shape[1]
    spectrum = np.fft.rfft(x, 2 * n, axis=1)
    acov = np.fft.irfft(spectrum * np.conj(spectrum), 2 * n, axis=1)[:, :n].mean(axis=0) / n
    if acov[0] <= 0:
        raise ValueError("series are constant; their autocorrelation is undefined")
    pairs = (acov[: n - n % 2] / acov[0]).reshape(-1, 2).sum(axis=1)
    stop = np.flatnonzero(pairs <= 0)
    pairs = np.minimum.accumulate(pairs[: stop[0]] if stop.size else pairs)
    return float(np.clip(2.0 * pairs.sum() - 1.0, 1.0, n))


def criterion_sample_size(log_likelihood_terms: np.ndarray) -> tuple[float, float]:
    """Effective number of independent samples behind BIC's sum of per-sample log-likelihoods.

    Parameters
    ----------
    log_likelihood_terms : array_like, shape (n_demos, n_points)
        ``log p(x)`` of every sample of every aligned demonstration under a fitted mixture.

    Returns
    -------
    n_effective : float
        ``n_demos * n_points / tau``.
    tau : float
        Integrated autocorrelation time (samples) of the terms' deviations from their mean over the
        demonstrations at the same instant (:func:`integrated_autocorrelation_time`).
    """
    terms = np.asarray(log_likelihood_terms, dtype=float)
    tau = integrated_autocorrelation_time(terms - terms.mean(axis=0, keepdims=True))
    return terms.size / tau, tau


def _fit_latent_gmm(Z: np.ndarray, n_demos: int, n_effective: float | str | None, **options):
    """The latent GMM on the criterion's sample size, the fit with every sample counted, and that sample size."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # every sample counted: BIC at the top of the range
        plain = fit_gmm(Z, criterion="bic", **options)
    if n_effective is None:
        return plain, plain, float(len(Z))
    if n_effective == "autocorrelation":
        n_effective, _ = criterion_sample_size(plain.gmm.logpdf(Z).reshape(n_demos, -1))
    elif isinstance(n_effective, str):
        raise ValueError(f"n_effective must be 'autocorrelation', a number or None, got {n_effective!r}")
    fit = fit_gmm(Z, criterion="bic", n_effective=float(n_effective), **options)
    return fit, plain, float(n_effective)


def build_skill_model(
    demonstrations: Sequence[tuple[np.ndarray, np.ndarray]],
    *,
    variance_threshold: float = 0.98,
    moc_threshold_percent: float = 25.0,
    n_points: int = 200,
    k_range: Iterable[int] = range(2, 31),
    random_state: int = 0,
    collapse_tol: float = 1e-7,
    n_effective: float | str | None = "autocorrelation",
) -> SkillModel:
    """Build the latent skill model from joint-space demonstrations.

    Parameters
    ----------
    demonstrations : sequence of (time_s (N_i,), q_deg (N_i, 6))
        Joint trajectories, Mitsubishi joint angles in degrees.
    variance_threshold : float
        PCA extraction criterion (thesis: 0.98).
    moc_threshold_percent : float
        Non-principal set threshold (thesis: 25 %).
    n_points : int
        Samples per demonstration after time alignment.
    k_range : iterable of int
        Candidate numbers of Gaussians (thesis: 2-30), chosen by BIC.
    random_state : int
        Seed of the K-means/EM initialisation.
    collapse_tol : float
        Relative covariance floor of :func:`stgmm_lib.mixture.fit_gmm`. The demonstrations converge on the grasp
        point, so the Gaussians at the end of the reach are legitimately thin (their smallest variance is of the
        order of the grasp precision); the default only keeps covariances above 10^-7 of the data's variance.
    n_effective : "autocorrelation", float or None
        Sample size of BIC: estimated from the autocorrelation of the demonstrations (default, see the module
        notes), a given number, or None for every sample counted (eq. 2.4 as in the thesis).

    Returns
    -------
    SkillModel
    """
    time_s, aligned = align_demonstrations(demonstrations, n_points=n_points)
    X = aligned.reshape(-1, 6)
    result = pca(X, threshold=variance_threshold)
    rotated, _ = varimax(result.raw_loadings)
    moc = magnitude_of_contribution(result.raw_loadings, result.eigenvalues)
    k = result.n_components
    data = _time_and_scores(time_s, aligned, result)
    centre, scale = data.mean(axis=0), data.std(axis=0)
    fit, plain, n_eff = _fit_latent_gmm((data - centre) / scale, len(aligned), n_effective, k_range=k_range,
                                        random_state=random_state, collapse_tol=collapse_tol)
    latent = _affine_gmm(fit.gmm, centre, np.diag(scale))
    V = result.eigenvectors[:, :k]
    A = np.zeros((7, 1 + k))
    A[0, 0] = 1.0
    A[1:, 1:] = V
    V_d = result.eigenvectors[:, k:]
    residual = (V_d * np.maximum(result.eigenvalues[k:], 1e-6)) @ V_d.T
    extra = np.zeros((7, 7))
    extra[1:, 1:] = residual
    joint = _affine_gmm(latent, np.concatenate([[0.0], result.mean]), A, extra)
    return SkillModel(result, rotated, moc, non_principal_joints(moc, threshold_percent=moc_threshold_percent),
                      latent, joint, residual, fit.scores.rename("bic"), time_s, aligned, JOINT_LABELS, n_eff,
                      plain.scores.rename("bic"))


def trajectory_smoothness(time_s: np.ndarray, q_deg: np.ndarray, *, min_amplitude_deg: float = 1.0) -> pd.DataFrame:
    """Smoothness of joint trajectories, per joint that moves by at least ``min_amplitude_deg``.

    * ``log_dimensionless_jerk``: ``ln((T^5 / A^2) integral q'''(t)^2 dt)`` with duration T and amplitude A
      (range) of the joint; a single minimum-jerk movement scores ``ln 720 = 6.58``, and every oscillation
      added raises it;
    * ``velocity_peaks``: local maxima of the joint speed ``|q'|`` above 10 % of its peak (1 for a single
      smooth movement).

    Parameters
    ----------
    time_s : array_like, shape (M,)
        Uniformly sampled times, s.
    q_deg : array_like, shape (M, J)
        Joint angles, degrees.

    Returns
    -------
    pandas.DataFrame
        Index: joint number (0-based) of the joints that move; columns as above.
    """
    t, q = np.asarray(time_s, dtype=float), np.asarray(q_deg, dtype=float)
    if t.ndim != 1 or q.ndim != 2 or len(t) != len(q) or len(t) < 8:
        raise ValueError(f"need times (M >= 8,) and angles (M, J), got shapes {t.shape} and {q.shape}")
    dt = float(np.mean(np.diff(t)))
    velocity = np.gradient(q, dt, axis=0)
    jerk = np.gradient(np.gradient(velocity, dt, axis=0), dt, axis=0)
    amplitude = np.ptp(q, axis=0)
    rows = {}
    for j in np.flatnonzero(amplitude >= min_amplitude_deg):
        speed = np.abs(velocity[:, j])
        peaks = (speed[1:-1] > speed[:-2]) & (speed[1:-1] >= speed[2:]) & (speed[1:-1] > 0.1 * speed.max())
        dimensionless = (t[-1] - t[0]) ** 5 / amplitude[j] ** 2 * np.sum(jerk[:, j] ** 2) * dt
        rows[int(j)] = {"log_dimensionless_jerk": float(np.log(dimensionless)), "velocity_peaks": int(peaks.sum())}
    return pd.DataFrame.from_dict(rows, orient="index").rename_axis("joint")


def trajectory_quality(model: SkillModel) -> pd.Series:
    """How well and how smoothly a skill model's GMR trajectory represents its demonstrations.

    Returns
    -------
    pandas.Series
        ``rms_to_mean_deg``: RMS difference between the GMR mean and the mean demonstration over time and joints;
        ``end_to_mean_deg``: the largest joint difference between their final postures;
        ``log_dimensionless_jerk``: the median over the moving joints, and ``velocity_peaks``: the most over the
        moving joints (:func:`trajectory_smoothness`).
    """
    t, q, _ = model.generalized_trajectory()
    mean_demo = model.demonstrations_deg.mean(axis=0)
    smooth = trajectory_smoothness(t, q)
    return pd.Series({"rms_to_mean_deg": float(np.sqrt(np.mean((q - mean_demo) ** 2))),
                      "end_to_mean_deg": float(np.abs(q[-1] - mean_demo[-1]).max()),
                      "log_dimensionless_jerk": float(smooth["log_dimensionless_jerk"].median()),
                      "velocity_peaks": int(smooth["velocity_peaks"].max())})


@dataclass(frozen=True)
class SkillModelSettings:
    """The sizes of notebook 06's skill-model recipe (thesis 4.3.3, Appendix B2).

    Attributes
    ----------
    n_demonstrations : int
        Phantom demonstrations recorded and screened on the RV-2F (thesis: 50).
    n_learning : int
        Accepted demonstrations drawn for the learning set (thesis: 6).
    n_points : int
        Samples per demonstration after time alignment.
    k_range : range
        Candidate numbers of Gaussians of the latent GMM (thesis: 2-30).
    """

    n_demonstrations: int
    n_learning: int
    n_points: int
    k_range: range


def skill_model_settings(quick: bool) -> SkillModelSettings:
    """Settings of the skill model in full mode (the thesis's) and in quick mode (100 samples, K = 2..15)."""
    if quick:
        return SkillModelSettings(n_demonstrations=50, n_learning=6, n_points=100, k_range=range(2, 16))
    return SkillModelSettings(n_demonstrations=50, n_learning=6, n_points=200, k_range=range(2, 31))
