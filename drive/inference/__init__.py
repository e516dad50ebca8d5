"""A trained model at work: ``drive-predict`` on any video, an agent played over a split (the score dumps
``drive-eval`` reads), and the attention records of the notebook."""
