"""Pure math for the contact-transition controllers: no simulator imports here.

Every function takes and returns numpy arrays and works in any dimension d (the 2-D study and the
iiwa share this code).
"""
