"""avsn.agent"""
