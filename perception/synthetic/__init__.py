"""The harness scene synthesizer: designs laid out on a table, rendered as stereo samples with their
truth."""

from perception.synthetic.scenes import SynthesisError, SynthKnobs, synthesize, write_synthetic_set

__all__ = ["SynthKnobs", "SynthesisError", "synthesize", "write_synthetic_set"]
