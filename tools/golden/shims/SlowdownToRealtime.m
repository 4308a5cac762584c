function SlowdownToRealtime(deltat)
% Stand-in: the golden run goes as fast as it can.
end
