function [T, frames] = panda_chain(model, q)
% Franka Panda URDF chain panda_link0 -> panda_link7: joint i has origin
% (model.xyz(i,:), model.rpy(i,:)) in its parent and turns about its local z.
% frames{i} is the pose of joint i's frame (after its origin, before its rotation).
  T = eye(4);
  frames = cell(1, 7);
  for i = 1:7
    r = model.rpy(i, :);
    O = [urdf_rpy(r(1), r(2), r(3)) model.xyz(i, :)'; 0 0 0 1];
    T = T * O;
    frames{i} = T;
    c = cos(q(i)); s = sin(q(i));
    T = T * [c -s 0 0; s c 0 0; 0 0 1 0; 0 0 0 1];
  end
end

function R = urdf_rpy(r, p, y)
  Rx = [1 0 0; 0 cos(r) -sin(r); 0 sin(r) cos(r)];
  Ry = [cos(p) 0 sin(p); 0 1 0; -sin(p) 0 cos(p)];
  Rz = [cos(y) -sin(y) 0; sin(y) cos(y) 0; 0 0 1];
  R = Rz * Ry * Rx;
end
