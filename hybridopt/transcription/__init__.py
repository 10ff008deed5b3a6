"""Transcriptions: collocation schemes, the multi-phase hybrid NLP, the contact-implicit NLP."""
