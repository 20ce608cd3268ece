"""The HMM baseline: a Gaussian HMM over joint audio-visual vectors, decoded from audio alone.

Simplification of Brand's voice puppetry (the paper's "HMM [4]"): one GaussianHMM (full covariances,
hmmlearn) is fitted to [audio features ; visual PCA coefficients] of the training frames. At test time
the audio marginal of each state (same transitions) gives a Viterbi state path, each frame's visual
output is that state's conditional mean of the visual part given the frame's audio, and the result is
smoothed with a Gaussian of `smooth_frames`. No entropy minimisation, no re-estimation of the visual
stream, one model per actor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class HMMBaseline:
    """A fitted model; arrays only, so it saves to an .npz without pickles."""

    startprob: np.ndarray
    transmat: np.ndarray
    means: np.ndarray  # (states, audio + visual)
    covars: np.ndarray  # (states, d, d)
    n_audio: int
    audio_mean: np.ndarray  # audio features are standardised before fitting
    audio_std: np.ndarray
    pca_mean: np.ndarray
    pca_basis: np.ndarray  # (components, channels)
    smooth_frames: float
    channels: np.ndarray | None = None  # the rig's channel names, as saved

    @classmethod
    def fit(cls, audio: np.ndarray, visual: np.ndarray, lengths: list[int], n_states: int = 12,
            n_components: int = 8, smooth_frames: float = 1.5, seed: int = 0, n_iter: int = 15) -> "HMMBaseline":
        """Fit on per-frame audio features (n, a) and visual targets (n, channels) of takes of `lengths`."""
        from hmmlearn.hmm import GaussianHMM

        a_mean, a_std = audio.mean(axis=0), audio.std(axis=0) + 1e-6
        audio = (audio - a_mean) / a_std
        mu = visual.mean(axis=0)
        _, _, vt = np.linalg.svd(visual - mu, full_matrices=False)
        basis = vt[:n_components]
        coeffs = (visual - mu) @ basis.T
        joint = np.concatenate([audio, coeffs], axis=1)
        model = GaussianHMM(n_components=n_states, covariance_type="full", n_iter=n_iter, random_state=seed,
                            min_covar=1e-3)
        model.fit(joint, lengths)
        covars = model.covars_
        covars = 0.5 * (covars + covars.transpose(0, 2, 1)) + 1e-6 * np.eye(covars.shape[1])[None]
        return cls(model.startprob_, model.transmat_, model.means_, covars, audio.shape[1], a_mean, a_std, mu, basis,
                   smooth_frames)

    def predict(self, audio: np.ndarray) -> np.ndarray:
        """(n, channels) visual prediction for one take's audio features (n, a)."""
        from hmmlearn.hmm import GaussianHMM
        from scipy.ndimage import gaussian_filter1d

        a = self.n_audio
        audio = (audio - self.audio_mean) / self.audio_std
        marginal = GaussianHMM(n_components=len(self.startprob), covariance_type="full")
        marginal.startprob_ = self.startprob
        marginal.transmat_ = self.transmat
        marginal.means_ = self.means[:, :a]
        marginal.covars_ = self.covars[:, :a, :a]
        states = marginal.predict(audio)
        out = np.empty((len(audio), self.means.shape[1] - a))
        for s in np.unique(states):
            rows = states == s
            s_aa = self.covars[s, :a, :a]
            s_va = self.covars[s, a:, :a]
            gain = s_va @ np.linalg.inv(s_aa)
            out[rows] = self.means[s, a:] + (audio[rows] - self.means[s, :a]) @ gain.T
        if self.smooth_frames:
            out = gaussian_filter1d(out, self.smooth_frames, axis=0, mode="nearest")
        return out @ self.pca_basis + self.pca_mean

    def save(self, path, channels: np.ndarray) -> None:
        """Write as .npz (arrays only), with the rig's channel names."""
        np.savez(path, channels=channels, startprob=self.startprob, transmat=self.transmat, means=self.means, covars=self.covars,
                 n_audio=self.n_audio, audio_mean=self.audio_mean, audio_std=self.audio_std, pca_mean=self.pca_mean, pca_basis=self.pca_basis, smooth_frames=self.smooth_frames)

    @classmethod
    def load(cls, path) -> "HMMBaseline":
        """Read a saved model (no pickles allowed)."""
        with np.load(path, allow_pickle=False) as z:
            return cls(z["startprob"], z["transmat"], z["means"], z["covars"], int(z["n_audio"]), z["audio_mean"],
                       z["audio_std"], z["pca_mean"],
                       z["pca_basis"], float(z["smooth_frames"]), z["channels"] if "channels" in z.files else None)
