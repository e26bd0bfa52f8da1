"""GRBL controllers over a serial link: the link, the streamer, the operator's session, codes."""
