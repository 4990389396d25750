"""Face capture for the database builder: video -> 468 face points a frame, head motion removed, in mm.

- `tracking`: MediaPipe Face Mesh over every frame of a video (cached), and a texture frame;
- `rigid`: the speaker's reference shape, a scale per sentence, the rigid fit that removes head motion;
- `cleaning`: garbage frames and gaps of one sentence, and its face-local motion;
- `markers`: motion-capture markers from CSV, which enter in place of tracking;
- `pipeline`: all of a corpus's sentences, tracked in parallel with one reference.

The steps, the coordinates and the cleaning rules are described in docs/capture.md.
"""

from .cleaning import (MAX_INTERIOR_GAP, SentenceMotion, fill_gaps, garbage_frames, motion_from_tracking,
                       pick_texture_frame)
from .markers import load_marker_csv
from .pipeline import CorpusMotion, track_corpus
from .rigid import SpeakerReference, head_pose, kabsch, rigid_remove, sentence_scale, similarity_scale, speaker_reference
from .tracking import CAPTURE_VERSION, Tracking, texture_frame, track_video

__all__ = ["CAPTURE_VERSION", "MAX_INTERIOR_GAP", "CorpusMotion", "SentenceMotion", "SpeakerReference", "Tracking",
           "fill_gaps", "garbage_frames", "head_pose", "kabsch", "load_marker_csv", "motion_from_tracking",
           "pick_texture_frame", "rigid_remove", "sentence_scale", "similarity_scale", "speaker_reference",
           "texture_frame", "track_corpus", "track_video"]
