"""Live speech input: audio chunks in, timed phones and face frames out, no transcript."""
