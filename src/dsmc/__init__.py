"""dsmc"""
