"""How far a shortcut's image is from the reference it replaces, as the closing notes report
it: mean FLIP (LDR, of the sRGB-encoded premultiplied colour over black) and the largest
absolute difference of any premultiplied channel. flip-evaluator is a dev dependency."""
import numpy as np

from hair_preview.addon.metrics.tone import srgb_encode


def image_error(reference: np.ndarray, test: np.ndarray) -> dict:
    import flip_evaluator as flip
    ref = srgb_encode(reference[..., :3]).astype(np.float32)
    got = srgb_encode(test[..., :3]).astype(np.float32)
    error, mean, _ = flip.evaluate(ref, got, "LDR", applyMagma=False)
    return {"mean_flip": round(float(mean), 4),
            "max_abs": round(float(np.max(np.abs(reference.astype(np.float64) - test))), 4)}
