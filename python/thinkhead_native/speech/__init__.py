"""Speech: text to sound with phone timing (TTS), timing files, forced alignment, live phone recognition."""
