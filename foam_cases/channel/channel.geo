// Straight rectangular channel (square duct) for cfpd_foam, SI units (m).
// x: flow direction, 0 (inlet) .. Lx (outlet); y: width 0 .. W; z: height 0 .. H
// (the floor is z = 0; gravity is -z).
//
// Parameters (override on the command line, e.g. gmsh -3 -setnumber h 6.8e-5 channel.geo):
//   Lx, W, H  channel length, width, height [m]
//   h         uniform target tet edge length [m]
//             (coarse 1.0e-4 -> 47,839 tets, medium 6.8e-5 -> 148,093, fine 3.57e-5 -> 995,207;
//              the Allrun -res option picks these, -h sets any value)
SetFactory("OpenCASCADE");

DefineConstant[ Lx = {10e-3, Name "Parameters/Lx: length [m]"} ];
DefineConstant[ W  = {1e-3,  Name "Parameters/W: width (y) [m]"} ];
DefineConstant[ H  = {1e-3,  Name "Parameters/H: height (z) [m]"} ];
DefineConstant[ h  = {1.0e-4, Name "Parameters/h: mesh size [m]"} ];

Box(1) = {0, 0, 0,  Lx, W, H};

// The end faces are picked by bounding box; the four side walls are the rest.
// OpenCASCADE pads bounding boxes by its tolerance (1e-7 here), so eps must be
// well above that (an eps of 1e-3*h silently selected nothing at h < 1e-4).
eps = 1e-3*(W < H ? W : H);
inl()  = Surface In BoundingBox {   -eps, -eps, -eps,     eps, W+eps, H+eps};
outl() = Surface In BoundingBox {Lx-eps, -eps, -eps,  Lx+eps, W+eps, H+eps};
wal()  = Boundary{ Volume{1}; };
wal() -= inl();
wal() -= outl();
If (#inl() != 1 || #outl() != 1 || #wal() != 4)
  Error("channel.geo: found %g inlet, %g outlet and %g wall surfaces, expected 1, 1 and 4",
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
