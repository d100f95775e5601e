// 90-degree bend of a circular pipe for cfpd_foam, SI units (m).
// Inlet leg along +x from x = 0 (inlet disc) to x = Lin, then a 90-degree bend of
// radius Rb (centre line) about the axis (Lin, Rb, z), then an outlet leg along +y
// of length Lout; the outlet disc is at y = Rb + Lout.  Pipe radius a.
//
// Parameters (gmsh -3 -setnumber h 1.25e-4 bend.geo):
//   a     pipe radius                     [m]
//   Rb    bend radius of the centre line  [m]   (curvature ratio R0 = Rb / a = 5.7)
//   Lin   inlet leg length                [m]
//   Lout  outlet leg length               [m]
//   h     uniform target tet edge length  [m]
// Physical groups: inlet, outlet (discs), walls (both straight legs), bend (the
// curved wall), fluid (volume).
SetFactory("OpenCASCADE");

DefineConstant[ a    = {1.0e-3,  Name "Parameters/a: pipe radius [m]"} ];
DefineConstant[ Rb   = {5.7e-3,  Name "Parameters/Rb: bend radius [m]"} ];
DefineConstant[ Lin  = {4.0e-3,  Name "Parameters/Lin: inlet leg [m]"} ];
DefineConstant[ Lout = {8.0e-3,  Name "Parameters/Lout: outlet leg [m]"} ];
DefineConstant[ h    = {2.0e-4,  Name "Parameters/h: mesh size [m]"} ];

Disk(1) = {0, 0, 0, a};                         // in the xy plane, normal +z
Rotate {{0, 1, 0}, {0, 0, 0}, Pi/2} { Surface{1}; }   // normal +x
leg1[] = Extrude {Lin, 0, 0} { Surface{1}; };
arc[]  = Extrude {{0, 0, 1}, {Lin, Rb, 0}, Pi/2} { Surface{leg1[0]}; };
leg2[] = Extrude {0, Lout, 0} { Surface{arc[0]}; };

// lateral surfaces of each extrusion: entries 2.. of the output
w1[] = leg1[{2 : #leg1[] - 1}];
wb[] = arc[{2 : #arc[] - 1}];
w2[] = leg2[{2 : #leg2[] - 1}];
If (#w1[] < 1 || #wb[] < 1 || #w2[] < 1)
  Error("bend.geo: extrusions gave %g, %g, %g lateral surfaces", #w1[], #wb[], #w2[]);
EndIf

Physical Surface("inlet")  = {1};
Physical Surface("outlet") = {leg2[0]};
Physical Surface("walls")  = {w1[], w2[]};
Physical Surface("bend")   = {wb[]};
Physical Volume("fluid")   = {leg1[1], arc[1], leg2[1]};

Mesh.MeshSizeMin = h;
Mesh.MeshSizeMax = h;
Mesh.MeshSizeFromCurvature = 0;
Mesh.MeshSizeFromPoints = 0;
Mesh.MeshSizeExtendFromBoundary = 0;
Mesh.Algorithm = 6;
Mesh.Algorithm3D = 1;
Mesh.Optimize = 1;
