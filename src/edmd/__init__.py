"""edmd"""
