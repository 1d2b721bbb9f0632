"""avsn.sim"""
