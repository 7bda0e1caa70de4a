"""Scene-level multi-agent predictor: encoder, scene mode queries, GMM decoder, losses."""
