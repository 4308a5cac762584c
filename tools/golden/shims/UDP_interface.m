classdef UDP_interface < handle
% Stand-in for the course's UDP link to the PyBullet viewer: nothing is sent, the robot
% state is never read back (the course runs with real_robot = false).
  methods
    function obj = UDP_interface(setup)
    end
    function [qL, qR] = udp_receive(obj, t)
      qL = zeros(1, 7);
      qR = zeros(1, 7);
    end
    function send(obj, t, bms)
    end
  end
end
