"""avsn.runtime"""
