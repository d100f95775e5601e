// Straight circular pipe for cfpd_foam, SI units (m).
// Axis along +x from x = 0 (inlet) to x = L (outlet), radius R.
//
// Parameters (override on the command line, e.g. gmsh -3 -setnumber h 6.27e-5 pipe.geo):
//   R  pipe radius            [m]
//   L  pipe length            [m]
//   h  uniform target tet edge length [m]; N_tets ~ 4.71 V / h^3 with V = pi R^2 L
//      (coarse 1.0e-4 -> 37,277 tets, medium 6.27e-5 -> 147,184, fine 3.3e-5 -> 985,191;
//       the Allrun -res option picks these, -h sets any value)
SetFactory("OpenCASCADE");

DefineConstant[ R = {0.5e-3, Name "Parameters/R: pipe radius [m]"} ];
DefineConstant[ L = {10e-3,  Name "Parameters/L: pipe length [m]"} ];
DefineConstant[ h = {1.0e-4, Name "Parameters/h: mesh size [m]"} ];

Cylinder(1) = {0, 0, 0,  L, 0, 0,  R};

// The end discs are picked by bounding box; the rest of the boundary is the
// wall. OpenCASCADE pads bounding boxes by its tolerance (1e-7 here), so eps
// must be well above that.
eps = 1e-3*R;
inl()  = Surface In BoundingBox {  -eps, -R-eps, -R-eps,    eps, R+eps, R+eps};
outl() = Surface In BoundingBox {L-eps, -R-eps, -R-eps,  L+eps, R+eps, R+eps};
wal()  = Boundary{ Volume{1}; };
wal() -= inl();
wal() -= outl();
If (#inl() != 1 || #outl() != 1 || #wal() < 1)
  Error("pipe.geo: found %g inlet, %g outlet and %g wall surfaces, expected 1, 1 and >= 1",
        #inl(), #outl(), #wal());
EndIf

Physical Surface("inlet")  = inl();
Physical Surface("outlet") = outl();
Physical Surface("walls")  = wal();
Physical Volume("fluid")   = {1};

// uniform size h everywhere
Mesh.MeshSizeMin = h;
Mesh.MeshSizeMax = h;
Mesh.MeshSizeFromCurvature = 0;
Mesh.MeshSizeFromPoints = 0;
Mesh.MeshSizeExtendFromBoundary = 0;
Mesh.Algorithm = 6;      // 2D: Frontal-Delaunay
Mesh.Algorithm3D = 1;    // 3D: Delaunay
Mesh.Optimize = 1;
