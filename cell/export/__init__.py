"""Programs out and back in: the neutral program format, the post-processors and the replay
(docs/program-format.md)."""
