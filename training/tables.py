"""Table 1's shape, shared by the evaluate stage, the Markdown report and the page: the paper's figures, the sets,
the rows' order and labels."""

from __future__ import annotations

import re

PAPER_TABLE1 = {  # Tian, Yuan, Liu 2019, Table 1 (their data, for reference only)
    "hmm": {"mean": 0.3222, "F1": 0.2345, "F2": 0.2593, "F3": 0.3211, "F4": 0.4123, "M1": 0.3756, "M2": 0.3301},
    "lstm": {"mean": 0.3046, "F1": 0.2132, "F2": 0.2410, "F3": 0.2914, "F4": 0.4038, "M1": 0.3644, "M2": 0.3140},
    "bilstm_attn_128": {"mean": 0.2965, "F1": 0.1875, "F2": 0.2365, "F3": 0.2876, "F4": 0.3714, "M1": 0.3751, "M2": 0.3210},
    "bilstm_attn_256": {"mean": 0.2891, "F1": 0.1817, "F2": 0.2336, "F3": 0.2819, "F4": 0.3648, "M1": 0.3624, "M2": 0.3104},
    "bilstm_attn_512": {"mean": 0.2883, "F1": 0.1821, "F2": 0.2328, "F3": 0.2798, "F4": 0.3661, "M1": 0.3589, "M2": 0.3098},
}
ROW_ORDER = ["hmm", "ridge", "lstm", "facegood", "bilstm_attn", "mean_pose"]  # row groups, Table 1's order first; sizes ascending within
LABELS = {"hmm": "HMM", "ridge": "ridge", "lstm": "LSTM", "facegood": "FACEGOOD", "mean_pose": "mean pose"}
SETS = ("F1", "F2", "F3", "F4", "M1", "M2")  # the paper's sets come first in a table; any others follow
MOTION_STD = 0.05  # motion_summary's medians are over the channels whose truth std (0-1 scale) is above this


def split_key(key: str) -> tuple[str, int]:
    """A model key's family and size: lstm_256 -> (lstm, 256), mean_pose -> (mean_pose, 0)."""
    m = re.match(r"^(lstm|bilstm_attn|facegood)_(\d+)$", key)
    return (m.group(1), int(m.group(2))) if m else (key, 0)


def row_order(keys) -> list[str]:
    """Keys in Table 1's row order (HMM, LSTM, ours by size, mean pose), others after."""
    rank = {k: i for i, k in enumerate(ROW_ORDER)}
    return sorted(keys, key=lambda k: (rank.get(split_key(k)[0], len(rank)), split_key(k)[1], k))


def label(key: str) -> str:
    """Row label in the Markdown table."""
    kind, size = split_key(key)
    if kind == "bilstm_attn":
        return f"ours-{size}"
    if kind in ("lstm", "facegood") and size:
        return f"{LABELS[kind]} ({size})"
    return LABELS.get(key, key)


def paper_rows(models: dict[str, dict[str, float]]) -> dict[str, dict[str, float]]:
    """Table 1's keys (hmm, lstm, bilstm_attn_H, mean_pose) as a summary: 'lstm' is the LSTM size with the best mean."""
    out = {k: v for k, v in models.items() if split_key(k)[0] != "lstm"}
    lstms = [k for k in models if split_key(k)[0] == "lstm"]
    if lstms:
        best = min(lstms, key=lambda k: models[k]["mean"])
        out["lstm"] = {**models[best], "model": best}
    return out


def leads(models: dict[str, dict[str, float]]) -> list[dict]:
    """Per column (mean, then the sets): our best network against the best baseline (mean pose left out), with the
    winner's lead in percent of the loser's RMSE; columns lacking either side are left out."""
    sets = {c for r in models.values() for c in r if c != "mean"}
    out = []
    for col in ["mean"] + [s for s in SETS if s in sets] + sorted(sets - set(SETS)):
        ours = [k for k in models if split_key(k)[0] == "bilstm_attn" and col in models[k]]
        rivals = [k for k in models if split_key(k)[0] not in ("bilstm_attn", "mean_pose") and col in models[k]]
        if not ours or not rivals:
            continue
        mine = min(ours, key=lambda k: (models[k][col], k))
        rival = min(rivals, key=lambda k: (models[k][col], k))
        a, b = models[mine][col], models[rival][col]
        winner_leads = 100 * (1 - min(a, b) / max(a, b)) if max(a, b) > 0 else 0.0
        out.append({"set": col, "ours": mine, "ours_rmse": a, "rival": rival, "rival_rmse": b,
                    "ours_wins": a <= b, "lead_pct": winner_leads})
    return out
