"""avsn.perception"""
