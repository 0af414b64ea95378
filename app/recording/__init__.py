"""Recordings of a session as MCAP: the file layout (mcap_file.py) and the recorder of one hand's Zenoh
streams (streams.py), which the dashboard's Record and `handmap record` both use."""
