"""References the device is checked against: the float64 mirror of the shader's own rays (mirror),
the converged true shadow factor (converged, on tiles), and a float64 replay of the threaded BVH
walk whose box and triangle tests the counting pass's must equal (walk)."""
