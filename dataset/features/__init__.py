"""Features: per-frame MFCC and LPC of the aligned audio (pure math) and the `features` stage that writes them."""
