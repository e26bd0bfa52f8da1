"""Lihuiyu M2-Nano boards (a K40's) over USB: codes, the job encoder, the packet stream, the link."""
