"""avsn.evaluation"""
