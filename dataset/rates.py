"""The rates every stage shares (the paper's, section 3.1): video at 30 FPS, audio at 44.1 kHz, 1470 samples per frame."""

SAMPLE_RATE = 44100
FPS = 30
SAMPLES_PER_FRAME = SAMPLE_RATE // FPS  # 1470: frame k owns samples [1470 k, 1470 (k + 1))
